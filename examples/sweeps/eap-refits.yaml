# Does refitting EAP's error function more often matter? Cart-pole, 200k steps a run.
method: transfer
settings: {task: cartpole, method: eap}
grid:
  rounds: [4, 10]
  seed: [0, 1]
metrics: [test_mean_return, nominal_return]
runs:  # 10 refits with the 4-refit run's error-sample budget (400 x 10 = 1000 x 4 states)
  - {rounds: 10, error_samples: 400, seed: 0}
  - {rounds: 10, error_samples: 400, seed: 1}
