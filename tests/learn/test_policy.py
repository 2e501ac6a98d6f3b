import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO, SAC

from fallsafe.errors import FallsafeError
from fallsafe.learn.policy import PolicyController, load_policy
from fallsafe.policies import shipped


def _observations(space, n: int = 40) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.normal(0.0, 3.0, space.shape) for _ in range(n)]


def test_act_is_predict_to_the_bit_for_a_gaussian_mlp_policy():
    policy = load_policy(shipped("walking/human"))
    assert policy._actor is not None  # the actor's own layers, not predict
    for obs in _observations(policy.model.observation_space):
        expected, _ = policy.model.predict(obs, deterministic=True)
        action = policy.act(obs)
        assert action.dtype == expected.dtype and np.array_equal(action, expected)
    # actions far outside the bounds are clipped, as predict clips them
    far = np.full(policy.model.observation_space.shape, 1e3)
    expected, _ = policy.model.predict(far, deterministic=True)
    assert np.array_equal(policy.act(far), expected)
    assert np.all(np.abs(policy.act(far)) <= policy.model.action_space.high)


def test_other_policies_act_through_predict(tmp_path):
    env = gym.make("Pendulum-v1")
    model = SAC("MlpPolicy", env, learning_starts=0, buffer_size=100, seed=0)
    controller = PolicyController(model)
    assert controller._actor is None
    obs = env.observation_space.sample()
    assert np.array_equal(controller.act(obs), model.predict(obs, deterministic=True)[0])
    discrete = PPO("MlpPolicy", gym.make("CartPole-v1"), n_steps=64, batch_size=64, seed=0)
    assert PolicyController(discrete)._actor is None
    obs = np.zeros(4, dtype=np.float32)
    assert PolicyController(discrete).act(obs) == discrete.predict(obs, deterministic=True)[0]


def test_a_file_that_is_not_a_policy_is_named(tmp_path):
    bad = tmp_path / "policy.zip"
    bad.write_text("not a zip")
    with pytest.raises(FallsafeError, match="not a policy"):
        load_policy(bad)
