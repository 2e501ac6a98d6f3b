"""Rewards minus what a fixed action earns from the same start: a counterfactual baseline.

Where the start of an episode decides most of its return (a push that fells the person
whatever the device does), PPO's advantages are mostly that start's noise. In simulation
the same start can be played twice: `CounterfactualBaseline` resets a twin of the task
with the same seed and options, rolls it to its end with a fixed action (zeros: the idle
device), and pays the agent its reward minus the twin's at the same step. The twin's
rewards do not depend on the agent's actions, so the objective's gradient is unchanged
while its variance loses the start's share: an episode's return becomes the agent's gain
over the fixed action.

An episode the agent ends early (a fall) pays, on its last step, minus the twin's
remaining rewards discounted to that step, so that the discounted sum taken away is the
twin's whole discounted return whenever the agent's episode ends: ending sooner never pays.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class CounterfactualBaseline(gym.Wrapper):
    """`env`'s rewards minus those `twin` (the same task) earns from the same reset taking
    `action` (default zeros) at every step; `gamma` discounts the twin's remaining rewards
    where the agent's episode ends first. `info['baseline_return']` holds the twin's
    undiscounted return at each reset."""

    def __init__(
        self,
        env: gym.Env,
        twin: gym.Env,
        gamma: float,
        action: np.ndarray | None = None,
    ) -> None:
        super().__init__(env)
        self.twin, self.gamma = twin, float(gamma)
        self.action = np.zeros(env.action_space.shape) if action is None else np.asarray(action)
        self.rng = np.random.default_rng()
        self.twin_rewards = np.zeros(0)
        self.t = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        start = int(self.rng.integers(2**31))  # one seed for both: the same start
        obs, info = self.env.reset(seed=start, options=options)
        self.twin.reset(seed=start, options=options)
        rewards = []
        while True:
            _, reward, terminated, truncated, _ = self.twin.step(self.action)
            rewards.append(float(reward))
            if terminated or truncated:
                break
        self.twin_rewards, self.t = np.array(rewards), 0
        return obs, {**info, "baseline_return": float(self.twin_rewards.sum())}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        rest = self.twin_rewards[self.t :]
        self.t += 1
        if terminated:  # the twin's rewards from here on, discounted to this step
            baseline = float(rest @ self.gamma ** np.arange(len(rest)))
        else:
            baseline = float(rest[0]) if len(rest) else 0.0
        return obs, float(reward) - baseline, terminated, truncated, info

    def close(self) -> None:
        self.twin.close()
        super().close()
