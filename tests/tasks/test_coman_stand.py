import gymnasium as gym
import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.evaluate.region import default_controller
from fallsafe.sim import Push


def test_zero_torque_falls_and_is_detected():
    env = gym.make("fallsafe/ComanStand-v0", actuation="torque")
    obs, _ = env.reset(seed=0)
    for _ in range(500):
        obs, _, terminated, truncated, info = env.step(np.zeros(23))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["fall_time"] is not None and info["fall_time"] < 2.0


def test_stands_five_seconds_under_pd():
    env = gym.make("fallsafe/ComanStand-v0")
    obs, _ = env.reset(seed=1)
    controller = default_controller(env.unwrapped)
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(controller.act(obs))
        steps += 1
        assert not terminated, f"fell at {info['fall_time']} s"
        if truncated:
            break
    assert info["time"] == pytest.approx(5.0)
    assert reward > 0.9
    assert env.unwrapped.data.qpos[2] > 0.45


def test_a_hard_backward_push_topples_it():
    env = gym.make("fallsafe/ComanStand-v0")
    obs, _ = env.reset(seed=0, options={"pushes": [Push("torso", np.pi, 120.0, 0.2, 0.5)]})
    controller = default_controller(env.unwrapped)
    for _ in range(300):
        obs, _, terminated, _, info = env.step(controller.act(obs))
        if terminated:
            break
    assert terminated and info["fall_time"] > 0.5


def test_same_seed_same_episode():
    runs = []
    for _ in range(2):
        env = gym.make("fallsafe/ComanStand-v0", init_noise=0.05)
        obs, _ = env.reset(seed=7)
        for _ in range(20):
            obs, *_ = env.step(np.full(23, 0.1))
        runs.append(obs)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_bad_actuation():
    with pytest.raises(FallsafeError, match="actuation"):
        gym.make("fallsafe/ComanStand-v0", actuation="magic")


def test_observation_noise_and_delay_touch_only_what_the_agent_sees():
    def run(**kwargs):
        env = gym.make("fallsafe/ComanStand-v0", **kwargs).unwrapped
        obs, _ = env.reset(seed=2)
        for _ in range(10):
            obs, *_ = env.step(np.zeros(23))
        return obs, env.data.qpos.copy()

    clean, qpos = run()
    noisy, noisy_qpos = run(obs_noise=0.01)
    late, _ = run(params={"sensor_delay": 0.05})
    np.testing.assert_array_equal(qpos, noisy_qpos)  # open loop: same physics
    assert 0.003 < np.std(noisy - clean) < 0.03
    np.testing.assert_array_equal(noisy, run(obs_noise=0.01)[0])  # seeded
    assert np.max(np.abs(late - clean)) > 1e-3


def test_noise_stays_seeded_across_parameter_changes():
    def run():
        env = gym.make("fallsafe/ComanStand-v0", obs_noise=0.01).unwrapped
        env.reset(seed=0)
        obs, _ = env.reset(options={"params": {"joint_damping": 0.5}})
        return obs

    np.testing.assert_array_equal(run(), run())


def test_push_times_must_fall_on_physics_steps():
    env = gym.make("fallsafe/ComanStand-v0")
    with pytest.raises(FallsafeError, match="push duration 0.003 s: expected a multiple"):
        env.reset(options={"pushes": [Push("torso", 0.0, 10.0, 0.003, 0.5)]})
