import json

import gymnasium as gym
import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.methods.transfer.config import TransferConfig
from fallsafe.methods.transfer.rollout import evaluate_returns
from fallsafe.methods.transfer.train import TransferTraining

QUIET = {"log": lambda _: None}


def _config(**kw):
    base = dict(task="cartpole", n_envs=4, n_steps=128, test_envs=6, rounds=2)
    return TransferConfig(**{**base, **kw})


def test_the_device_study_defaults_to_the_theses_15_people_and_settings_override_them():
    device = TransferConfig(task="assistive")
    assert (device.n_train_envs, device.n_validation_envs, device.test_envs) == (7, 3, 5)
    pole = TransferConfig(task="cartpole", test_envs=4)
    assert (pole.n_train_envs, pole.n_validation_envs, pole.test_envs) == (20, 10, 4)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["cartpole", "cartpole-swingup"])
def test_dr_training_beats_the_untrained_policy_on_the_same_environments(task, tmp_path):
    config = _config(task=task, method="dr", total_steps=30_000)
    run = TransferTraining(config, tmp_path, **QUIET)
    untrained = run.new_model(run.venv_for("learn"))
    testing = run.environments.testing(6)
    before = evaluate_returns(
        run.config.task_id, run.observed,
        lambda o: untrained.policy.predict(o.astype(np.float32), deterministic=True)[0],
        testing,
    )  # fmt: skip
    manifest = run.run()
    assert manifest["metrics"]["test_mean_return"] > np.mean(before) + 50
    assert manifest["steps"] <= 30_000 and manifest["error_steps"] == 0


@pytest.mark.slow
def test_eap_counts_its_error_samples_and_ships_its_error_function(tmp_path):
    config = _config(method="eap", total_steps=20_000, error_samples=64)
    manifest = TransferTraining(config, tmp_path, **QUIET).run()
    fits = manifest["metrics"]["error_fits"]
    assert len(fits) == 2 and all(f["samples"] == 64 for f in fits)
    # the second fit first scores the first one on its new samples
    assert "previous_fit_mse" not in fits[0] and fits[1]["previous_fit_mse"] > 0
    assert manifest["error_steps"] == 2 * 64 * 2 * 5  # rounds x samples x 2 envs x T
    assert manifest["steps"] == manifest["ppo_steps"] + manifest["error_steps"] <= 20_000
    assert (tmp_path / "error_function.pt").is_file() and (tmp_path / "policy.zip").is_file()
    curve = json.loads((tmp_path / "curve.json").read_text())
    assert curve[-1]["steps"] > curve[0]["steps"]


@pytest.mark.slow
def test_same_seed_same_result(tmp_path):
    a = TransferTraining(_config(method="up", total_steps=4096, rounds=1), tmp_path / "a", **QUIET)
    b = TransferTraining(_config(method="up", total_steps=4096, rounds=1), tmp_path / "b", **QUIET)
    assert a.run()["metrics"]["test_returns"] == b.run()["metrics"]["test_returns"]
    assert json.loads((tmp_path / "a/curve.json").read_text()) == json.loads(
        (tmp_path / "b/curve.json").read_text()
    )


@pytest.mark.slow
def test_two_eap_runs_of_one_seed_train_alike_whatever_ran_between(tmp_path):
    import torch

    config = _config(method="eap", total_steps=12_000, error_samples=64)
    a = TransferTraining(config, tmp_path / "a", **QUIET).run()
    torch.linalg.lstsq(torch.rand(9, 3), torch.rand(9, 1))  # work between, as other tests do
    b = TransferTraining(config, tmp_path / "b", **QUIET).run()
    assert a["metrics"]["test_returns"] == b["metrics"]["test_returns"]
    assert a["metrics"]["error_fits"] == b["metrics"]["error_fits"]


def test_a_run_draws_again_for_values_its_task_refuses_and_logs_them(tmp_path, monkeypatch):
    from fallsafe.tasks.transfer import Cartpole

    plain = TransferTraining(_config(method="dr"), tmp_path / "plain", **QUIET)
    answers = iter([False] + [True] * 100)  # the first draw refused, every later one taken
    monkeypatch.setattr(Cartpole, "admits", lambda self, values: next(answers), raising=False)
    lines = []
    run = TransferTraining(_config(method="dr"), tmp_path / "refusing", log=lines.append)
    assert len(run.environments.rejected) == 1
    assert run.environments.rejected[0] == plain.environments.train[0]  # shifted up by one
    assert run.environments.train[0] == plain.environments.train[1]
    assert any("cannot take part" in line for line in lines)


def test_the_error_function_starts_from_the_runs_seed_whatever_the_process_drew(tmp_path):
    import torch

    a = TransferTraining(_config(method="eap"), tmp_path / "a", **QUIET)
    torch.rand(7)
    b = TransferTraining(_config(method="eap"), tmp_path / "b", **QUIET)
    c = TransferTraining(_config(method="eap", seed=1), tmp_path / "c", **QUIET)
    first, second, other = (r.error_fn.encoder[0].weight for r in (a, b, c))
    assert torch.equal(first, second) and not torch.equal(first, other)


def test_the_error_function_draws_other_initial_weights_than_the_policy(tmp_path):
    import torch

    run = TransferTraining(_config(method="eap"), tmp_path, **QUIET)
    first = run.error_fn.encoder[0]
    # what a layer of the same shape draws from torch seeded with the run's seed, as SB3
    # seeds it for the policy's networks
    torch.manual_seed(run.config.seed)
    same_stream = torch.nn.Linear(first.in_features, first.out_features)
    assert not torch.allclose(first.weight, same_stream.weight)


@pytest.mark.slow
def test_killed_eap_run_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    config = _config(method="eap", total_steps=20_000, error_samples=64, rounds=3)
    saves = {"n": 0}
    original = TransferTraining.save_chunk

    def save_then_die(self):
        original(self)
        saves["n"] += 1
        if saves["n"] == 2:
            raise KeyboardInterrupt  # killed after pre-training and one round

    monkeypatch.setattr(TransferTraining, "save_chunk", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        TransferTraining(config, tmp_path, **QUIET).run()
    monkeypatch.setattr(TransferTraining, "save_chunk", original)
    with pytest.raises(FallsafeError, match="--resume"):
        TransferTraining(config, tmp_path, **QUIET)
    manifest = TransferTraining(config, tmp_path, resume=True, **QUIET).run()
    assert len(manifest["metrics"]["error_fits"]) == 3
    whole = TransferTraining(config, tmp_path / "whole", **QUIET).run()
    assert manifest["ppo_steps"] == whole["ppo_steps"]
    with pytest.raises(FallsafeError, match="another config"):
        TransferTraining(_config(method="eap", total_steps=30_000, error_samples=64, rounds=3),
                         tmp_path, resume=True, **QUIET).run()  # fmt: skip


def test_budget_too_small_for_eap_is_refused(tmp_path):
    with pytest.raises(FallsafeError, match="raise total_steps"):
        TransferTraining(_config(method="eap", total_steps=5000), tmp_path, **QUIET).run()
    # no pre-training iteration: no states for the first error-function fit to start from
    small = _config(method="eap", total_steps=2000, error_samples=20, rounds=1)
    with pytest.raises(FallsafeError, match="0 PPO steps of EAP pre-training"):
        TransferTraining(small, tmp_path / "small", **QUIET).run()


@pytest.mark.slow
def test_eap_trains_on_the_quadruped_given_its_observable_parameters(tmp_path):
    config = TransferConfig(
        task="quadruped-walk", method="eap", total_steps=6000, n_envs=2, n_steps=256,
        rounds=1, error_samples=40, test_envs=2, n_train_envs=3, n_validation_envs=2,
    )  # fmt: skip
    manifest = TransferTraining(config, tmp_path, **QUIET).run()
    assert manifest["task"] == "fallsafe/QuadrupedWalk-v0"
    assert manifest["observed"] == ["kp", "kd", "torso_mass", "thigh_mass", "calf_mass"]
    fit = manifest["metrics"]["error_fits"][0]
    assert fit["samples"] == 40 and np.isfinite(fit["mse"])
    assert len(manifest["metrics"]["test_returns"]) == 2


@pytest.mark.parametrize("task, std", [("cartpole", 1.0), ("quadruped-walk", np.exp(-1.6))])
def test_a_reference_gait_task_starts_exploring_close_to_its_zero_action(task, std, tmp_path):
    # On the quadruped, a = 0 follows the reference trot; SB3's std 1 would wreck it.
    training = TransferTraining(
        TransferConfig(task=task, method="dr", n_envs=1, test_envs=1), tmp_path, **QUIET
    )
    model = training.new_model(training.venv_for("learn"))
    assert model.policy.log_std.exp().detach().numpy() == pytest.approx(std, rel=1e-5)


def test_task_options_reach_the_training_and_error_environments(tmp_path):
    options = {"reset_noise_scale": 0.0}
    run = TransferTraining(_config(method="eap", task_options=options), tmp_path, **QUIET)
    for kind in ("learn", "pretrain"):
        env = run.venv_for(kind).unwrapped.envs[0].unwrapped
        assert env._reset_noise_scale == 0.0


def test_a_task_option_the_task_does_not_take_is_refused(tmp_path):
    with pytest.raises(FallsafeError, match="task_options.*push_sideways"):
        TransferTraining(_config(task_options={"push_sideways": 1.0}), tmp_path, **QUIET)


def test_a_privileged_critic_on_a_task_without_a_critic_state_is_refused(tmp_path):
    with pytest.raises(FallsafeError, match="offers no critic state"):
        TransferTraining(_config(critic="privileged"), tmp_path, **QUIET)


@pytest.mark.slow
def test_a_privileged_critic_trains_beside_a_policy_that_acts_on_the_device_state(tmp_path):
    from fallsafe.methods.transfer.policy import TransferPolicy

    config = TransferConfig(
        task="assistive", method="eap", critic="privileged", total_steps=8000, n_envs=2,
        n_steps=256, rounds=1, error_samples=20, test_envs=1, n_train_envs=2,
        n_validation_envs=1,
    )  # fmt: skip
    run = TransferTraining(config, tmp_path, **QUIET)
    venv = run.venv_for("round")
    # the policy's 17 + 4 + 6, then the critic's 75
    assert venv.observation_space.shape == (17 + 4 + 6 + 75,)
    manifest = run.run()
    assert len(manifest["metrics"]["test_returns"]) == 1
    curve = json.loads((tmp_path / "curve.json").read_text())
    # every iteration's but each chunk's first (a chunk's learn() starts a new logger)
    explained = [row["explained_variance"] for row in curve if "explained_variance" in row]
    assert len(explained) >= len(curve) - 2 and np.all(np.isfinite(explained))
    policy, _ = TransferPolicy.load(tmp_path)
    assert policy.observation_shape == (17 + 4,) and policy.critic_dim == 75
    assert policy.act(np.zeros(21)).shape == (4,)


def test_scaled_rewards_resume_with_the_killed_runs_return_statistics(tmp_path, monkeypatch):
    from stable_baselines3 import PPO

    from fallsafe.learn.reward_scale import return_statistics

    config = _config(method="dr", total_steps=2048, normalise_reward=True)  # 2 chunks of 1024
    original = TransferTraining.save_chunk
    saved = {}

    def save_then_die(self):
        original(self)
        saved.update(self._return_stats())
        raise KeyboardInterrupt  # killed after the first chunk

    monkeypatch.setattr(TransferTraining, "save_chunk", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        TransferTraining(config, tmp_path, **QUIET).run()
    assert saved["count"] > 1000 and saved["var"] > 0  # a return's spread, 1024 steps in
    monkeypatch.setattr(TransferTraining, "save_chunk", original)
    resumed = TransferTraining(config, tmp_path, resume=True, **QUIET)
    at_start = []

    def learn(model, *args, **kwargs):  # the second chunk starts from the saved statistics
        at_start.append(return_statistics(model.get_env()))
        return model

    monkeypatch.setattr(PPO, "learn", learn)
    resumed.run()
    assert at_start == [saved]
    # the rewards PPO sees are the task's over the return's spread
    venv = resumed.scaler
    assert venv.normalize_reward(np.array([3.0])) == pytest.approx(
        3.0 / np.sqrt(saved["var"] + venv.epsilon), rel=1e-6
    )


def test_an_idle_baseline_pays_the_training_rewards_over_the_zero_actions(tmp_path):
    from fallsafe.learn.counterfactual import CounterfactualBaseline

    run = TransferTraining(_config(method="dr", reward_baseline="idle"), tmp_path, **QUIET)
    venv = run.venv_for("learn")
    wrappers = []
    env = venv.envs[0]
    while isinstance(env, gym.Wrapper):
        wrappers.append(env)
        env = env.env
    baseline = next(w for w in wrappers if isinstance(w, CounterfactualBaseline))
    assert baseline.gamma == 0.99
    venv.reset()
    # zero forces: the cart-pole's own twin, so nothing gained or lost
    _, rewards, _, _ = venv.step(np.zeros((venv.num_envs, 1)))
    assert np.all(rewards == 0.0)
