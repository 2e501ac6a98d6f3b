"""The environments of a transfer experiment, and the error-aware observation.

`EnvironmentSet` draws the list D of (mu, nu) from a task's training ranges and splits it
into training and validation sets; the reference environment is the task's nominal one.
`ParameterSchedule` gives each episode one of a list of parameter values.

`ErrorAwareVecEnv` makes the error-aware observation (s, mu, e). How e enters what PPO
stores: at every step the wrapper queries the current policy's mean action with e = 0,
a = pi(s, mu, 0), asks the error function e = E(s, a, mu), and returns (s, mu, e) as the
observation. PPO samples the applied action a_hat from pi(. | s, mu, e) and stores exactly
that observation with a_hat, so the likelihoods of its update are those of the actions
that were taken. `ZeroErrorVecEnv` appends e = 0 (pre-training, and the shape PPO sees).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from fallsafe.errors import FallsafeError
from fallsafe.learn.counterfactual import CounterfactualBaseline
from fallsafe.learn.critic_state import CriticStateInInfo, extended_box
from fallsafe.params import ParameterSpace


def observed_names(
    method: str, space: ParameterSpace, observable: Sequence[str] | None = None
) -> list[str]:
    """The parameters a method's policy is given beside the state: none (DR), mu (EAP),
    mu and nu (UP). `observable` replaces the task's mu (the split ablation)."""
    mu = [space.get(n).name for n in observable] if observable is not None else space.subset(True)
    if method == "dr":
        return []
    if method == "eap":
        return mu
    return mu + [n for n in space.names if n not in mu]


@dataclass
class EnvironmentSet:
    """D: training and validation parameter values, the reference (nominal) values, and
    the drawn values that the task refused (`rejected`, drawn again in their place)."""

    space: ParameterSpace
    train: list[dict[str, float]]
    validation: list[dict[str, float]]
    reference: dict[str, float]
    rejected: list[dict[str, float]] = field(default_factory=list)

    @classmethod
    def draw(
        cls,
        space: ParameterSpace,
        n_train: int,
        n_validation: int,
        seed: int,
        reference: int | Literal["centre"] | None = None,
        admits: Callable[[dict[str, float]], bool] | None = None,
    ) -> EnvironmentSet:
        """`reference`: None for the nominal environment, "centre" for the middle of every
        training range, k for the k-th of a seeded sequence of draws from the training
        ranges (the reference ablation). `admits`:
        whether drawn values can take part (a person the walking policy walks); a draw it
        refuses is skipped, kept in `rejected`, and the next one taken in its place."""
        rng = np.random.default_rng([seed, 55])
        n = n_train + n_validation
        values: list[dict[str, float]] = []
        rejected: list[dict[str, float]] = []
        while len(values) < n:
            drawn = space.sample(rng, "train")
            if admits is None or admits(drawn):
                values.append(drawn)
                continue
            rejected.append(drawn)
            if len(rejected) > 2 * n:
                raise FallsafeError(
                    f"{len(rejected)} of {len(rejected) + len(values)} draws from the training "
                    f"ranges cannot take part (the first: {rejected[0]}); expected most to"
                )
        ref = space.defaults()
        if reference == "centre":
            ref = space.denormalise(np.zeros(len(space.names)))
            if admits is not None and not admits(ref):
                raise FallsafeError(
                    f"reference centre: the middle of the training ranges ({ref}) cannot take "
                    "part; expected a reference the task admits (give None or a draw k)"
                )
        elif reference is not None:
            ref = _reference_draw(space, reference, admits)
        return cls(space, values[:n_train], values[n_train:], ref, rejected)

    def testing(self, n: int, seed: int = 2021) -> list[dict[str, float]]:
        """Unseen environments from the testing ranges (the same for every method)."""
        rng = np.random.default_rng([seed, 77])
        return [self.space.sample(rng, "test") for _ in range(n)]


def _reference_draw(
    space: ParameterSpace, k: int, admits: Callable[[dict[str, float]], bool] | None
) -> dict[str, float]:
    """The k-th admitted draw of reference k's own stream (the same for every seed): a
    reference the task refuses (a person who cannot walk) would pre-train EAP on falls."""
    draws = np.random.default_rng([k, 88])
    admitted, tried = 0, 0
    while True:
        drawn = space.sample(draws, "train")
        tried += 1
        if admits is None or admits(drawn):
            admitted += 1
            if admitted == k + 1:
                return drawn
        if tried > 2 * (k + 1) + 10:
            raise FallsafeError(
                f"reference {k}: {tried - admitted} of {tried} draws from the training ranges "
                "cannot take part; expected most to"
            )


class ParameterSchedule(gym.Wrapper):
    """Each episode takes one of `choices` (uniformly, seeded)."""

    def __init__(self, env: gym.Env, choices: Sequence[dict[str, float]], seed: int) -> None:
        super().__init__(env)
        self.choices = list(choices)
        self.rng = np.random.default_rng(seed)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        values = self.choices[int(self.rng.integers(len(self.choices)))]
        return self.env.reset(seed=seed, options={**(options or {}), "params": values})


def make_vec_env(
    task: str,
    observed: Sequence[str],
    choices: Sequence[dict[str, float]],
    n_envs: int,
    seed: int,
    options: Mapping[str, Any] | None = None,
    critic_state: bool = False,
    baseline_gamma: float | None = None,
) -> VecEnv:
    """n_envs copies of `task` observing the parameters `observed`, each episode's values
    from `choices`; `options` go to the task. With `critic_state` each info carries the
    task's critic state (`fallsafe.learn.critic_state`); with `baseline_gamma` the rewards
    are those over the zero action's from the same start (`fallsafe.learn.counterfactual`,
    that discount where an episode ends first)."""

    def make(i: int) -> Callable[[], gym.Env]:
        def thunk() -> gym.Env:
            env = gym.make(task, observed=list(observed), **(options or {}))
            if critic_state:
                env = CriticStateInInfo(env)
            if baseline_gamma is not None:
                twin = gym.make(task, observed=list(observed), **(options or {}))
                env = CounterfactualBaseline(env, twin, baseline_gamma)
            # Monitor: episode returns reach PPO's ep_info_buffer (the learning curve).
            return Monitor(ParameterSchedule(env, choices, seed * 1000 + i))

        return thunk

    venv = DummyVecEnv([make(i) for i in range(n_envs)])
    venv.seed(seed)
    return venv


class _AppendError(VecEnvWrapper):
    """Appends an error vector to every observation (terminal ones included)."""

    def __init__(self, venv: VecEnv, error_dim: int) -> None:
        super().__init__(venv, observation_space=extended_box(venv.observation_space, error_dim))
        self.error_dim = error_dim

    def errors(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _augment(self, obs: np.ndarray) -> np.ndarray:
        return np.concatenate([obs, self.errors(obs)], axis=1).astype(np.float32)

    def reset(self) -> np.ndarray:
        return self._augment(self.venv.reset())

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:  # SB3 bootstraps truncated episodes from these
            if "terminal_observation" in info:
                info["terminal_observation"] = self._augment(info["terminal_observation"][None])[0]
        return self._augment(obs), rewards, dones, infos


class ZeroErrorVecEnv(_AppendError):
    """(s, mu) -> (s, mu, 0)."""

    def errors(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), self.error_dim), dtype=np.float32)


class ErrorAwareVecEnv(_AppendError):
    """(s, mu) -> (s, mu, E(s, pi(s, mu, 0), mu)); see the module docstring.

    `mean_action(obs)` is the current policy's deterministic action for a batch of full
    observations; `error_fn` is an ErrorFunction; `state_dim` splits s from mu.
    """

    def __init__(
        self,
        venv: VecEnv,
        error_fn,
        mean_action: Callable[[np.ndarray], np.ndarray],
        state_dim: int,
    ) -> None:
        super().__init__(venv, error_fn.error_dim)
        self.error_fn, self.mean_action, self.state_dim = error_fn, mean_action, state_dim

    def errors(self, obs: np.ndarray) -> np.ndarray:
        zero = np.concatenate([obs, np.zeros((len(obs), self.error_dim))], axis=1)
        a0 = self.mean_action(zero.astype(np.float32))
        s, mu = obs[:, : self.state_dim], obs[:, self.state_dim :]
        return self.error_fn.error(s, a0, mu).astype(np.float32)
