import json

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from fallsafe.bodies import human
from fallsafe.errors import FallsafeError
from fallsafe.methods.assist import WalkingConfig, WalkingTraining, people
from fallsafe.tasks.human_walk import HumanWalk

TINY = dict(
    n_envs=8,
    n_steps=256,
    minibatch=512,
    push_max=0.0,
    episode_seconds=4.0,
    learning_rate=3e-4,
    body_sampling_from=None,
    threads=1,
    seed=0,
)


def _returns(model, seeds=range(8)) -> float:
    env = HumanWalk(push_max=0.0, episode_seconds=4.0)
    total = []
    for seed in seeds:
        obs, _ = env.reset(seed=100 + seed)
        done, episode = False, 0.0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            episode += reward
            done = terminated or truncated
        total.append(episode)
    return float(np.mean(total))


@pytest.mark.slow
def test_training_learns_to_imitate_longer(tmp_path):
    """80k steps (about a minute): the policy earns more imitation reward from the same
    start states than the untrained one, which tracks the bare reference and falls."""
    torch.manual_seed(0)
    config = WalkingConfig(total_steps=80_000, **TINY)
    run = WalkingTraining(config, tmp_path / "run", log=lambda _: None, tensorboard=False)
    manifest = run.run()
    trained = PPO.load(tmp_path / "run" / "policy.zip", device="cpu")
    untrained = PPO(
        "MlpPolicy",
        run.make_env(0),
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [128, 128], "log_std_init": -1.0},
    )
    assert _returns(trained) > 1.15 * _returns(untrained)
    assert manifest["steps"] >= 80_000 and manifest["task"] == "fallsafe/HumanWalk-v0"
    for key in ("config", "seed", "wall_time_s", "versions", "metrics"):
        assert key in json.loads((tmp_path / "run" / "manifest.json").read_text())


def test_checkpoints_resume_and_refuse_mixed_runs(tmp_path):
    small = dict(TINY, n_steps=64, checkpoint_every=1)
    out = tmp_path / "run"
    WalkingTraining(
        WalkingConfig(total_steps=1024, **small), out, log=lambda _: None, tensorboard=False
    ).run()
    state = json.loads((out / "checkpoint" / "state.json").read_text())
    assert state["num_timesteps"] == 1024 and len(state["curve"]) == 2
    with pytest.raises(FallsafeError, match="--resume"):
        WalkingTraining(WalkingConfig(total_steps=2048, **small), out)
    with pytest.raises(FallsafeError, match="another config"):
        WalkingTraining(
            WalkingConfig(total_steps=2048, **dict(small, gamma=0.9)),
            out,
            resume=True,
            log=lambda _: None,
            tensorboard=False,
        ).run()
    manifest = WalkingTraining(
        WalkingConfig(total_steps=2048, **small),
        out,
        resume=True,
        log=lambda _: None,
        tensorboard=False,
    ).run()
    assert manifest["steps"] == 2048 and manifest["resumed_at_iterations"] == [2]
    assert [row["iteration"] for row in json.loads((out / "curve.json").read_text())] == [
        1,
        2,
        3,
        4,
    ]


def test_curriculum_switches_envs_to_new_people(tmp_path):
    config = WalkingConfig(
        total_steps=1024,
        **dict(TINY, n_steps=64, body_sampling_from=512, body_sampling_survival=0.0),
    )
    run = WalkingTraining(config, tmp_path / "run", log=lambda _: None, tensorboard=False)
    run.run()
    sampling = [env.body_sampling for env in run.env.envs]
    assert sampling == ["none"] * config.default_body_envs + ["train"] * (
        8 - config.default_body_envs
    )


def test_the_fifteen_people_are_repeatable_and_in_range():
    a, b = people(15, seed=3), people(15, seed=3)
    assert a == b and len({p["height"] for p in a}) == 15
    for p in a:
        human.HumanShape(**p)
        assert human.TRAIN_RANGES["mass"][0] <= p["mass"] <= human.TRAIN_RANGES["mass"][1]


def test_curriculum_waits_until_episodes_walk_to_their_end(tmp_path):
    config = WalkingConfig(
        total_steps=1024, **dict(TINY, n_steps=64, body_sampling_from=0, body_sampling_survival=1.0)
    )
    run = WalkingTraining(config, tmp_path / "run", log=lambda _: None, tensorboard=False)
    run.run()  # from step 0 by its own rule, as body_sampling_from = 0 asks
    assert run.bodies_from == 0
    config = WalkingConfig(
        total_steps=1024, **dict(TINY, n_steps=64, body_sampling_from=1, body_sampling_survival=1.0)
    )
    run = WalkingTraining(config, tmp_path / "run2", log=lambda _: None, tensorboard=False)
    run.run()  # an untrained policy never walks 4 s: no switch
    assert run.bodies_from is None
    assert {env.body_sampling for env in run.env.envs} == {"none"}


def test_drawn_bodies_widen_from_the_default_body(tmp_path):
    config = WalkingConfig(
        total_steps=1024,
        **dict(TINY, n_steps=64, body_sampling_from=0, body_sampling_survival=0.0),
        body_widening_steps=2048,
    )
    run = WalkingTraining(config, tmp_path / "run", log=lambda _: None, tensorboard=False)
    run.run()
    spreads = [
        row["body_spread"] for row in json.loads((tmp_path / "run" / "curve.json").read_text())
    ]
    assert spreads == sorted(spreads) and 0.0 < spreads[-1] < 1.0


def test_a_resumed_run_keeps_widening_from_where_it_stopped(tmp_path):
    def config(steps: int) -> WalkingConfig:
        return WalkingConfig(
            total_steps=steps,
            **dict(TINY, n_steps=64, body_sampling_from=0, body_sampling_survival=0.0),
            body_widening_steps=2048,
            checkpoint_every=1,
        )

    out = tmp_path / "run"
    WalkingTraining(config(1024), out, log=lambda _: None, tensorboard=False).run()
    run = WalkingTraining(config(1536), out, resume=True, log=lambda _: None, tensorboard=False)
    run.run()
    spreads = [row["body_spread"] for row in json.loads((out / "curve.json").read_text())]
    # the first iteration after the resume draws bodies at 1024 steps' spread, not at 0
    assert spreads == sorted(spreads) and spreads[2] == pytest.approx(1024 / 2048)


def test_a_run_can_start_from_another_runs_policy_and_draw_hidden_dynamics(tmp_path):
    small = dict(n_envs=2, n_steps=256, minibatch=256, epochs=1, body_sampling_from=0,
                 body_widening_steps=0, default_body_envs=0)  # fmt: skip
    first = tmp_path / "first"
    WalkingTraining(WalkingConfig(total_steps=512, **small), first, log=lambda _: None,
                    tensorboard=False).run()  # fmt: skip
    lines = []
    config = WalkingConfig(total_steps=512, init_policy=str(first), dynamics_sampling="all",
                           **small)  # fmt: skip
    run = WalkingTraining(config, tmp_path / "second", log=lines.append, tensorboard=False)
    manifest = run.run()
    assert f"starting from the weights of {first}" in lines
    assert manifest["task_kwargs"]["dynamics_sampling"] == "all"
    assert {env.params["pd_kp"] for env in run.env.envs} != {625.0}  # drawn, not the default
    with pytest.raises(FallsafeError, match="no policy.zip"):
        bad = WalkingConfig(total_steps=512, init_policy=str(tmp_path), **small)
        WalkingTraining(bad, tmp_path / "third", log=lambda _: None, tensorboard=False).run()


def test_the_walked_person_reaches_the_tasks_that_load_the_walker(tmp_path):
    from fallsafe.evaluate.gait import observation_options
    from fallsafe.tasks.assisted_walk import AssistedWalk, load_human

    config = WalkingConfig(total_steps=256, **dict(TINY, n_envs=2, n_steps=128, minibatch=256),
                           person={"torque_limit": 120.0})  # fmt: skip
    out = tmp_path / "run"
    WalkingTraining(config, out, log=lambda _: None, tensorboard=False).run()
    assert observation_options(str(out))["person"] == {"torque_limit": 120.0}
    human, options = load_human(out)
    worn = AssistedWalk(human=human, human_options=options, switch="off")
    worn.reset(seed=0)
    assert np.allclose(worn.torque_limit, 120.0)
    with pytest.raises(ValueError, match="person: unknown parameter 'leg_mass'"):
        WalkingConfig(person={"leg_mass": 3.0})
