"""A trained transfer policy as a controller: EAP adds its predicted error to what it sees."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from fallsafe.errors import FallsafeError
from fallsafe.methods.transfer.error import ErrorFunction


class TransferPolicy:
    """`act(obs)` for one of a task's observations or a batch of them, as the method
    observes them.

    For EAP: e = E(s, pi(s, mu, 0), mu), then pi(s, mu, e), deterministic. A model
    trained with a privileged critic takes observations with the critic state appended,
    which its actor does not read: zeros stand in for it."""

    def __init__(self, model, error_fn: ErrorFunction | None, state_dim: int) -> None:
        self.model, self.error_fn, self.state_dim = model, error_fn, state_dim
        size = model.observation_space.shape[0]
        self.critic_dim = size - getattr(model.policy, "actor_inputs", size)

    @property
    def observation_shape(self) -> tuple[int, ...]:
        """The observations `act` takes: the task's, with mu appended (EAP's error is its
        own to add)."""
        size = self.model.observation_space.shape[0] - self.critic_dim
        return (size - (self.error_fn.error_dim if self.error_fn is not None else 0),)

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        """The policy's deterministic action for a batch of what its actor reads."""
        obs = obs.astype(np.float32)
        if self.critic_dim:
            obs = np.concatenate([obs, np.zeros((len(obs), self.critic_dim), np.float32)], 1)
        return self.model.policy.predict(obs, deterministic=True)[0]

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim == 1:
            return self.act(obs[None])[0]
        if self.error_fn is None:
            return self.mean_action(obs)
        return self.mean_action(np.concatenate([obs, self.error(obs)], axis=1))

    def error(self, obs: np.ndarray) -> np.ndarray:
        """EAP's e = E(s, pi(s, mu, 0), mu) for a batch of observations (s, mu)."""
        zero = np.concatenate([obs, np.zeros((len(obs), self.error_fn.error_dim))], axis=1)
        s, mu = obs[:, : self.state_dim], obs[:, self.state_dim :]
        return self.error_fn.error(s, self.mean_action(zero), mu)

    @classmethod
    def load(cls, folder: str | Path) -> tuple[TransferPolicy, dict]:
        """A run folder (policy.zip, manifest.json, error_function.pt for EAP), and its
        manifest; `manifest["observed"]` names the parameters its observations append."""
        from stable_baselines3 import PPO

        folder = Path(folder)
        try:
            manifest = json.loads((folder / "manifest.json").read_text())
            model = PPO.load(folder / "policy.zip", device="cpu")
        except Exception as err:
            first = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise FallsafeError(
                f"'{folder}' is not a transfer policy folder (expected manifest.json and "
                f"policy.zip from fallsafe train transfer): {first}"
            ) from None
        eap = manifest["config"]["method"] == "eap"
        error_fn = ErrorFunction.load(folder / "error_function.pt") if eap else None
        import gymnasium as gym

        import fallsafe.tasks  # noqa: F401 - registers the ids

        state_dim = gym.make(manifest["task"]).observation_space.shape[0]  # s without mu
        if "observed" not in manifest:  # made before the split ablation: the task's split
            from fallsafe.methods.transfer.envs import observed_names

            space = gym.make(manifest["task"]).unwrapped.parameter_space()
            manifest["observed"] = observed_names(manifest["config"]["method"], space)
        return cls(model, error_fn, state_dim), manifest
