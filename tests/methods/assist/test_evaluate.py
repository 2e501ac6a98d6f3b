import json

import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.evaluate.gait import SAMPLES
from fallsafe.methods.assist.config import RecoveryConfig
from fallsafe.methods.assist.evaluate import device_region_config, evaluate_device, hip_torques
from fallsafe.methods.assist.predictor import FALLS, RECOVERS, FallPredictor, make_pipeline
from fallsafe.methods.assist.recovery import RecoveryTraining


@pytest.fixture(scope="module")
def device(tmp_path_factory):
    """A briefly trained recovery policy and a predictor that fires on a large angular
    acceleration of the pelvis frame (its first reading)."""
    root = tmp_path_factory.mktemp("device")
    config = RecoveryConfig(
        total_steps=128, n_envs=2, n_steps=64, minibatch=64, epochs=1, checkpoint_every=1
    )
    RecoveryTraining(config, root / "policy", log=lambda _: None, tensorboard=False).run()
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 1.0, (400, 10))
    y = np.where(np.abs(x[:, 0]) > 2.0, FALLS, RECOVERS)
    FallPredictor(make_pipeline(C=10.0).fit(x, y), {}).save(root / "predictor")
    return root / "policy", root / "predictor"


@pytest.mark.slow
def test_device_evaluation_writes_the_three_regions_and_their_ratios(device, tmp_path):
    policy, predictor = device
    report = evaluate_device(
        policy, tmp_path, predictor, directions=3, trials=1, magnitude_max=300.0, log=print
    )
    saved = json.loads((tmp_path / "device.json").read_text())
    for key in ("human_alone", "worn_idle", "with_device"):
        region = saved[key]["region"]
        assert len(region["max_force_N"]) == 3 and region["area_N2"] >= 0
    for key, switch in (("with_device", "predictor"), ("worn_idle", "off")):
        assert saved[key]["region"]["config"]["task"] == "fallsafe/AssistedWalk-v0"
        assert saved[key]["region"]["config"]["task_kwargs"]["switch"] == switch
    areas = {k: saved[k]["region"]["area_N2"] for k in ("human_alone", "worn_idle", "with_device")}
    if areas["human_alone"]:
        assert report["area_ratio"] == pytest.approx(areas["with_device"] / areas["human_alone"])
    if areas["worn_idle"]:
        assert report["area_ratio_over_worn_idle"] == pytest.approx(
            areas["with_device"] / areas["worn_idle"]
        )
    assert (tmp_path / "device_region.png").stat().st_size > 1000


def test_hip_torques_over_the_cycle_and_the_device_within_its_limit(device):
    policy, predictor = device
    out = hip_torques(policy, predictor, trials=2)
    for name in ("alone", "with_device", "device"):
        assert len(out[name]["left"]["mean_Nm"]) == 2 * SAMPLES  # the push's cycle and the next
    assert out["device_within_limit"] and out["device_torque_limit_Nm"] == 30.0


def test_the_default_design_uses_the_shipped_predictor(device, tmp_path):
    policy, _ = device
    config = device_region_config(policy)
    assert config.task_kwargs["predictor"].endswith("assist/both-2d")
    with pytest.raises(FallsafeError, match="manifest"):
        device_region_config(tmp_path)


def test_switched_at_the_push_the_device_is_on_from_its_onset_without_a_predictor(device):
    import gymnasium as gym

    from fallsafe.bodies import human
    from fallsafe.sim.push import Push

    policy, _ = device
    config = device_region_config(policy, switch="push", directions=1, trials=1)
    assert config.task_kwargs["switch"] == "push" and config.task_kwargs["predictor"] is None
    env = gym.make(config.task, **config.task_kwargs).unwrapped
    env.reset(seed=0, options={"pushes": [Push(human.PELVIS, 0.0, 100.0, 0.05, 0.6)]})
    states = []
    while env.data.time < 0.8:
        env.step(np.zeros(env.action_space.shape))
        states.append((env.data.time, env.device_on))
    assert all(on == (t >= 0.6 - 1e-9) for t, on in states)
    with pytest.raises(FallsafeError, match="switch"):
        device_region_config(policy, switch="later")


def test_the_shipped_predictor_fires_on_a_fall_and_not_on_walking():
    from fallsafe.methods.assist.predictor import (
        FallPredictor,
        PredictorConfig,
        _make_env,
        push_walk,
    )
    from fallsafe.policies import shipped

    predictor = FallPredictor.load(shipped("assist/both-2d"))
    config = PredictorConfig(bodies="default", horizon=2.0)
    env = _make_env(config)
    strong = config.model_copy(update={"push_max": 10000.0})
    walks = [push_walk(env, strong, np.random.default_rng(s), None) for s in range(3)]
    fall = next(w for w in walks if w["magnitude"] > 4000.0)
    assert np.isfinite(fall["fall_time"])
    assert (predictor.predict_walk(fall["features"]) == FALLS).any()
    weak = config.model_copy(update={"push_max": 1e-3})
    walk = push_walk(env, weak, np.random.default_rng(0), None)
    assert np.isnan(walk["fall_time"])
    assert np.mean(predictor.predict_walk(walk["features"]) == FALLS) < 0.05
