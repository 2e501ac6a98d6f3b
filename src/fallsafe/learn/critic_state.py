"""A privileged critic for PPO: the value network sees the simulator's state, the policy
only its own observation (an asymmetric actor-critic, Pinto et al. 2018).

In simulation the critic may read what no sensor measures (the full body state, the push
being applied, the hidden parameters); it exists only in training, so the deployed policy
still acts on its sensors alone. What the critic explains of the return is what PPO's
advantages no longer carry as noise.

- A task offers its critic state through `critic_state()` (a 1-D array) and
  `critic_observation_space` (a Box of its shape).
- `CriticStateInInfo` (a gymnasium wrapper, inside Monitor) puts that state into every
  step's and reset's info under `'critic_state'`.
- `CriticStateVecEnv` (the outermost VecEnv wrapper) appends it to each observation,
  terminal observations included (SB3 bootstraps truncated episodes from them).
- `PrivilegedCriticPolicy` is SB3's MLP actor-critic whose actor sees only the first
  `actor_inputs` entries of each observation (`ActorInputs`: the rest are zeros to it)
  and whose critic sees all of them.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.spaces import Box
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from fallsafe.errors import FallsafeError

INFO_KEY = "critic_state"


def extended_box(space: Box, extra: int) -> Box:
    """`space` with `extra` unbounded entries appended."""
    low = np.concatenate([space.low, np.full(extra, -np.inf)]).astype(np.float32)
    high = np.concatenate([space.high, np.full(extra, np.inf)]).astype(np.float32)
    return Box(low, high, dtype=np.float32)


def critic_state_size(env: gym.Env) -> int:
    """The size of a task's critic state; a clear error for a task that offers none."""
    space = getattr(env.unwrapped, "critic_observation_space", None)
    if space is None:
        raise FallsafeError(
            f"{env.spec.id if env.spec else type(env.unwrapped).__name__} offers no critic "
            "state: expected a task with critic_state() and critic_observation_space "
            "(fallsafe/AssistiveTransfer-v0, fallsafe/AssistedWalk-v0)"
        )
    return int(space.shape[0])


class CriticStateInInfo(gym.Wrapper):
    """Every step's and reset's info carries the task's `critic_state()`."""

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return obs, {**info, INFO_KEY: self.env.unwrapped.critic_state()}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = {**info, INFO_KEY: self.env.unwrapped.critic_state()}
        return obs, reward, terminated, truncated, info


class CriticStateVecEnv(VecEnvWrapper):
    """Appends each copy's critic state (from its info, see `CriticStateInInfo`) to its
    observation: after a step that ended an episode, the new episode's from the reset's
    info, and the ended one's to its terminal observation."""

    def __init__(self, venv: VecEnv, size: int) -> None:
        super().__init__(venv, observation_space=extended_box(venv.observation_space, size))
        self.size = size

    def _state(self, info: dict[str, Any]) -> np.ndarray:
        if INFO_KEY not in info:
            raise FallsafeError(
                "an info without a critic state: wrap each env in CriticStateInInfo"
            )
        return np.asarray(info[INFO_KEY], dtype=np.float32)

    def reset(self) -> np.ndarray:
        obs = self.venv.reset()
        states = [self._state(info) for info in self.venv.unwrapped.reset_infos]
        return np.concatenate([obs, np.stack(states)], axis=1).astype(np.float32)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        states = []
        for i, info in enumerate(infos):
            if dones[i]:
                end = self._state(info)
                info["terminal_observation"] = np.concatenate(
                    [info["terminal_observation"], end]
                ).astype(np.float32)
                states.append(self._state(self.venv.unwrapped.reset_infos[i]))
            else:
                states.append(self._state(info))
        obs = np.concatenate([obs, np.stack(states)], axis=1).astype(np.float32)
        return obs, rewards, dones, infos


class ActorInputs(BaseFeaturesExtractor):
    """The observation with every entry from `actor_inputs` on set to zero: the actor's
    layers keep their shape and learn nothing from the critic's entries."""

    def __init__(self, observation_space: Box, actor_inputs: int) -> None:
        super().__init__(observation_space, features_dim=int(observation_space.shape[0]))
        self.actor_inputs = actor_inputs

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        flat = observations.flatten(1)
        kept = flat[:, : self.actor_inputs]
        return torch.cat([kept, torch.zeros_like(flat[:, self.actor_inputs :])], dim=1)


class PrivilegedCriticPolicy(ActorCriticPolicy):
    """SB3's MLP actor-critic with the actor on the first `actor_inputs` entries of each
    observation and the critic on all of them (separate networks)."""

    def __init__(self, *args: Any, actor_inputs: int, **kwargs: Any) -> None:
        kwargs["share_features_extractor"] = False
        super().__init__(*args, **kwargs)
        size = int(self.observation_space.shape[0])
        if not 0 < actor_inputs <= size:
            raise FallsafeError(
                f"actor_inputs {actor_inputs}: expected 1 to the observation's {size} entries"
            )
        self.actor_inputs = int(actor_inputs)
        # the extractors hold no weights: replacing the actor's after the optimiser was made
        # leaves the optimiser's parameters as they are
        self.features_extractor = ActorInputs(self.observation_space, self.actor_inputs)
        self.pi_features_extractor = self.features_extractor

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "actor_inputs": self.actor_inputs}
