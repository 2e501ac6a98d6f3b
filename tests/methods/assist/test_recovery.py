import json

import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.methods.assist.config import RecoveryConfig
from fallsafe.methods.assist.recovery import RecoveryTraining


def _config(**kwargs) -> RecoveryConfig:
    base = {"n_envs": 2, "n_steps": 64, "minibatch": 64, "epochs": 1, "checkpoint_every": 1}
    return RecoveryConfig(**{**base, **kwargs})


def test_training_writes_the_policy_and_resumes_to_a_larger_budget(tmp_path):
    out = tmp_path / "run"
    first = RecoveryTraining(_config(total_steps=256), out, log=lambda _: None, tensorboard=False)
    manifest = first.run()
    assert manifest["steps"] == 256 and manifest["task"] == "fallsafe/AssistedWalk-v0"
    assert manifest["task_kwargs"]["torque_limit"] == 30.0
    assert (out / "policy.zip").is_file()
    again = RecoveryTraining(
        _config(total_steps=512), out, resume=True, log=lambda _: None, tensorboard=False
    )
    manifest = again.run()
    assert manifest["steps"] == 512 and manifest["resumed_at_iterations"] == [2]
    curve = json.loads((out / "curve.json").read_text())
    assert [row["iteration"] for row in curve] == [1, 2, 3, 4]
    with pytest.raises(FallsafeError, match="sensors"):
        RecoveryTraining(_config(sensors="imu"), out, resume=True, log=lambda _: None).run()


def test_the_policy_acts_on_the_designs_sensors_only(tmp_path):
    training = RecoveryTraining(
        _config(total_steps=128, sensors="imu", actuation="3d"),
        tmp_path / "imu",
        log=lambda _: None,
        tensorboard=False,
    )
    training.run()
    from fallsafe.learn.policy import load_policy

    policy = load_policy(tmp_path / "imu")
    assert policy.model.observation_space.shape == (6,)
    assert policy.model.action_space.shape == (4,)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="predictor"):
        RecoveryConfig(switch="predictor")
    with pytest.raises(ValueError, match="torque_limit"):
        RecoveryConfig(torque_limit=float("nan"))
    with pytest.raises(ValueError, match="net"):
        RecoveryConfig(net=[0])
    with pytest.raises(ValueError, match="switch_delay"):
        RecoveryConfig(switch="predictor", predictor="p", switch_delay=0.06)
    with pytest.raises(ValueError, match="skip_idle"):
        RecoveryConfig(plan_pieces=6, skip_idle=False)


def test_a_plan_policy_chooses_the_whole_plan_and_keeps_its_switch(tmp_path):
    """With plans the policy's action is the plan (pieces x hips) and every step of
    training is one decision; the manifest keeps the plan and the switch's delay, so that
    evaluations switch and play it as in training."""
    from fallsafe.learn.policy import load_policy
    from fallsafe.methods.assist.evaluate import evaluation_kwargs

    config = _config(
        total_steps=16, n_steps=8, minibatch=8, plan_pieces=3, action_repeat=5, switch_delay=0.06
    )
    manifest = RecoveryTraining(
        config, tmp_path / "plan", log=lambda _: None, tensorboard=False
    ).run()
    assert load_policy(tmp_path / "plan").model.action_space.shape == (6,)
    kwargs = evaluation_kwargs(tmp_path / "plan")
    assert (kwargs["plan_pieces"], kwargs["switch_delay"]) == (3, 0.06)
    assert manifest["steps"] == 16


def test_training_pushes_come_from_the_human_alones_region(tmp_path):
    region = {"directions_deg": [0, 120, 240], "max_force_N": [600.0, 300.0, 450.0]}
    gait = tmp_path / "gait.json"
    gait.write_text(json.dumps({"seconds": 20.0, "region": region}))
    config = _config(push_boundary=str(gait), push_scale=(0.9, 1.1))
    training = RecoveryTraining(config, tmp_path / "run", log=lambda _: None)
    kwargs = training.task_kwargs()
    assert kwargs["push_boundary"] == region and kwargs["push_scale"] == [0.9, 1.1]
    env = training.make_env(seed=0)
    env.reset()
    for copy in env.envs:
        (push,) = copy.pushes
        angle = np.degrees(push.direction) % 360.0
        edge = np.interp(angle, [0, 120, 240, 360], [600.0, 300.0, 450.0, 600.0])
        assert 0.9 * edge - 1e-9 <= push.magnitude <= 1.1 * edge + 1e-9
    env.close()


def test_a_bad_push_boundary_file_is_named(tmp_path):
    bad = tmp_path / "region.json"
    bad.write_text("{not json")
    with pytest.raises(FallsafeError, match="push_boundary region: cannot read"):
        RecoveryTraining(_config(push_boundary=str(bad)), tmp_path / "a").task_kwargs()
    bad.write_text(json.dumps({"area_N2": 3.0}))
    with pytest.raises(FallsafeError, match="expected a region.json"):
        RecoveryTraining(_config(push_boundary=str(bad)), tmp_path / "b").task_kwargs()
    with pytest.raises(ValueError, match="push_scale"):
        RecoveryConfig(push_scale=(1.5, 1.0))


def test_scaled_rewards_leave_the_curve_in_the_tasks_units_and_resume_with_their_scale(
    tmp_path,
):
    quiet = {"log": lambda _: None, "tensorboard": False}
    # one iteration of 2 x 400 steps: every copy ends an episode (at most 7 s after the push)
    plain = RecoveryTraining(_config(total_steps=800, n_steps=400), tmp_path / "plain", **quiet)
    plain.run()
    scaled_config = _config(total_steps=800, n_steps=400, normalise_reward=True)
    scaled = RecoveryTraining(scaled_config, tmp_path / "scaled", **quiet)
    scaled.run()
    # the first iteration acts before any update: the same episodes, counted in the task's
    # rewards, whatever PPO then learns from
    first = [json.loads((tmp_path / n / "curve.json").read_text())[0] for n in ("plain", "scaled")]
    assert first[0]["mean_return"] == pytest.approx(first[1]["mean_return"])
    stats = json.loads((tmp_path / "scaled" / "checkpoint" / "state.json").read_text())
    assert stats["return_stats"]["count"] > 1 and stats["return_stats"]["var"] > 0
    longer = _config(total_steps=1600, n_steps=400, normalise_reward=True)
    resumed = RecoveryTraining(longer, tmp_path / "scaled", resume=True, **quiet)
    model = resumed._model()
    assert resumed.scaler is model.get_env()
    assert resumed.scaler.ret_rms.count == stats["return_stats"]["count"]
