"""Samples for the error function, and zero-shot evaluation, in batches of environments.

`StateRecorder` keeps simulator states (qpos, qvel) seen in training rollouts.
`error_samples` is the thesis's "Train an Error Prediction Function" data step: from
recorded states, simulate T steps in the reference environment and in a validation
environment, both following the policy with e = 0; the target is s_ref^T - s^T.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

MeanAction = Callable[[np.ndarray], np.ndarray]


class StateRecorder(VecEnvWrapper):
    """Records every `every`-th step's simulator state (qpos, qvel, time) of each
    sub-environment (time: a task whose reference moves with it, such as a gait's phase)."""

    def __init__(self, venv: VecEnv, every: int = 10, capacity: int = 20_000) -> None:
        super().__init__(venv)
        self.every, self.capacity, self._count = every, capacity, 0
        self.states: list[tuple[np.ndarray, np.ndarray, float]] = []

    def reset(self) -> np.ndarray:
        return self.venv.reset()

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        result = self.venv.step_wait()
        self._count += 1
        if self._count % self.every == 0:
            for env in self.venv.envs:  # a DummyVecEnv: the envs are here
                data = env.unwrapped.data
                self.states.append((data.qpos.copy(), data.qvel.copy(), float(data.time)))
            del self.states[: max(0, len(self.states) - self.capacity)]
        return result


class EnvBatch:
    """`n` unwrapped copies of a task observing mu, stepped together."""

    def __init__(
        self, task: str, n: int, observed: Sequence[str], options: Mapping[str, Any] | None = None
    ) -> None:
        self.envs = [gym.make(task, observed=list(observed), **(options or {})).unwrapped
                     for _ in range(n)]  # fmt: skip
        for env in self.envs:
            env.reset(seed=0)

    def start(
        self,
        params: Sequence[dict[str, float]],
        states: Sequence[tuple[np.ndarray, np.ndarray, float]],
    ) -> np.ndarray:
        obs = []
        for env, values, (qpos, qvel, time) in zip(self.envs, params, states, strict=False):
            env.set_params(values)
            obs.append(env.restore_state(qpos, qvel, time))
        return np.array(obs)

    def step(self, actions: np.ndarray, obs: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """Step the live environments; the others keep their last observation."""
        out = obs.copy()
        for i in np.flatnonzero(alive):
            o, _, terminated, _, _ = self.envs[i].step(actions[i])
            out[i] = o
            alive[i] = not terminated
        return out


def error_samples(
    task: str,
    mean_action: MeanAction,
    states: Sequence[tuple[np.ndarray, np.ndarray]],
    validation: Sequence[dict[str, float]],
    reference: dict[str, float],
    horizon: int,
    error_dim: int,
    state_dim: int,
    rng: np.random.Generator,
    observed: Sequence[str],
    batch: int = 32,
    options: Mapping[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(s0, a0, mu, s_ref^T - s^T) for each state in `states`, with a random validation
    environment each; both rollouts follow the policy with e = 0. `observed` names mu;
    `options` go to the task."""
    ref_batch = EnvBatch(task, batch, observed, options)
    val_batch = EnvBatch(task, batch, observed, options)
    rows: list[tuple[np.ndarray, ...]] = []
    for start in range(0, len(states), batch):
        chunk = states[start : start + batch]
        n = len(chunk)
        picks = [validation[int(i)] for i in rng.integers(len(validation), size=n)]
        obs_ref = ref_batch.start([reference] * n, chunk)
        obs_val = val_batch.start(picks, chunk)

        def act(obs: np.ndarray) -> np.ndarray:
            return mean_action(np.concatenate([obs, np.zeros((len(obs), error_dim))], axis=1))

        a0 = act(obs_val)
        s0, mu = obs_val[:, :state_dim].copy(), obs_val[:, state_dim:].copy()
        alive_ref, alive_val = np.ones(n, bool), np.ones(n, bool)
        for _ in range(horizon):
            obs_ref = ref_batch.step(act(obs_ref), obs_ref, alive_ref)
            obs_val = val_batch.step(act(obs_val), obs_val, alive_val)
        rows.append((s0, a0, mu, obs_ref[:, :state_dim] - obs_val[:, :state_dim]))
    return tuple(np.concatenate(col) for col in zip(*rows, strict=True))  # type: ignore[return-value]


def evaluate_episodes(
    task: str,
    observed: Sequence[str],
    act: Callable[[np.ndarray], np.ndarray],
    environments: Sequence[dict[str, float]],
    seed: int = 0,
    max_steps: int = 1000,
    options: Mapping[str, Any] | None = None,
) -> list[dict[str, float | bool]]:
    """One deterministic episode per environment (episode i reset with seed + i), until it
    ends (terminated, or truncated where the task ends its own episodes) or after
    `max_steps`: each episode's return and whether it terminated (the task's fall). `act`
    maps a batch of the task's observations (with the parameters `observed` appended) to
    actions; `options` go to the task."""
    envs = [gym.make(task, observed=list(observed), **(options or {})).unwrapped
            for _ in environments]  # fmt: skip
    obs = np.array(
        [env.reset(seed=seed + i, options={"params": values})[0]
         for i, (env, values) in enumerate(zip(envs, environments, strict=True))]
    )  # fmt: skip
    returns = np.zeros(len(envs))
    fell = np.zeros(len(envs), bool)
    alive = np.ones(len(envs), bool)
    for _ in range(max_steps):
        if not alive.any():
            break
        actions = act(obs)
        for i in np.flatnonzero(alive):
            o, r, terminated, truncated, _ = envs[i].step(actions[i])
            obs[i], returns[i], fell[i] = o, returns[i] + r, terminated
            alive[i] = not (terminated or truncated)
    return [{"return": float(r), "fell": bool(f)} for r, f in zip(returns, fell, strict=True)]


def evaluate_returns(
    task: str,
    observed: Sequence[str],
    act: Callable[[np.ndarray], np.ndarray],
    environments: Sequence[dict[str, float]],
    seed: int = 0,
    max_steps: int = 1000,
    options: Mapping[str, Any] | None = None,
) -> list[float]:
    """`evaluate_episodes`' returns."""
    episodes = evaluate_episodes(task, observed, act, environments, seed, max_steps, options)
    return [float(e["return"]) for e in episodes]
