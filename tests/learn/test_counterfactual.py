import gymnasium as gym
import numpy as np
import pytest

import fallsafe.tasks  # noqa: F401 - registers the ids
from fallsafe.learn.counterfactual import CounterfactualBaseline


class Corridor(gym.Env):
    """Pays 1 + the action per step for 10 steps; an action above 0.5 falls (ends it)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        self.t += 1
        fell = float(action[0]) > 0.5
        return np.zeros(1, np.float32), 1.0 + float(action[0]), fell, self.t == 10, {}


def _discounted(rewards, gamma):
    return float(np.dot(rewards, gamma ** np.arange(len(rewards))))


@pytest.mark.parametrize("fall_at", [None, 0, 4])
def test_the_discounted_return_is_the_agents_minus_the_fixed_actions_however_it_ends(fall_at):
    gamma = 0.9
    env = CounterfactualBaseline(Corridor(), Corridor(), gamma)
    _, info = env.reset(seed=0)
    assert info["baseline_return"] == 10.0
    paid, raw = [], []
    for t in range(10):
        action = np.array([1.0 if t == fall_at else 0.2])
        _, reward, terminated, truncated, _ = env.step(action)
        paid.append(reward)
        raw.append(1.0 + action[0])
        if terminated or truncated:
            break
    twin = _discounted(np.ones(10), gamma)
    assert _discounted(paid, gamma) == pytest.approx(_discounted(raw, gamma) - twin)


def test_the_idle_device_earns_exactly_nothing_over_itself():
    def task():
        return gym.make("fallsafe/AssistiveTransfer-v0")

    env = CounterfactualBaseline(task(), task(), 0.99)
    for episode in range(2):
        _, info = env.reset(seed=3 if episode == 0 else None)
        rewards = []
        while True:
            _, reward, terminated, truncated, _ = env.step(np.zeros(4))
            rewards.append(reward)
            if terminated or truncated:
                break
        assert info["baseline_return"] > 0 and np.all(np.array(rewards) == 0.0)
