"""The relay objective: a child policy's episode ends, rewarded, in its parent's good zone.

A step whose state lies in the parent's good zone (`RelayNode.in_good_zone`: valued above
the parent's threshold, near the states the parent learnt from) ends the episode
(terminated) and, with `relay` on, adds alpha * V_parent(s) to its reward; PPO's
discounting makes the bonus alpha gamma^t_f V_parent(s_t_f). NR (`relay` off) keeps the
task's reward and its own ends only.

V_parent is taken in the task's reward units (`RelayNode.value_in_reward_units`): the
critics learn returns divided by their running spread, and on the hopper get-up the
root's normalised value at standing was 2.25 where its return is 226, so a bonus of 30
times the normalised value was worth less than the parent's own return, and children
learnt to stand up and fall outside the parent's zone (150 raw) rather than hand over.
`reward_units=False` keeps that earlier bonus (runs made before the units were fixed).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class RelayObjective(gym.Wrapper):
    def __init__(
        self,
        env: gym.Env,
        parent,
        alpha: float = 30.0,
        relay: bool = True,
        reward_units: bool = True,
    ):
        """`parent`: the parent's RelayNode (its model, threshold, zone and return scale)."""
        super().__init__(env)
        self.parent, self.alpha, self.relay = parent, alpha, relay
        self.reward_units = reward_units

    def step(self, action) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.relay and not terminated and self.parent.in_good_zone(obs):
            value = (
                self.parent.value_in_reward_units(obs)
                if self.reward_units
                else self.parent.value(obs)
            )
            reward += self.alpha * value
            terminated = True
            info["handed_over"] = True
        return obs, reward, terminated, truncated, info

    # The relay task's interface passes through to the env.
    def __getattr__(self, name: str):
        return getattr(self.env, name)
