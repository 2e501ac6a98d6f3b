"""Training zero-shot transfer policies (thesis chapter 5): EAP, and the DR and UP baselines.

- dr: PPO over the training environments D, neither mu nor nu observed;
- up: the same with mu and nu given to the policy (an upper reference: a real system
  cannot give nu);
- eap: pre-train pi(a | s, mu_0, e = 0) in the reference (nominal) environment for
  `pretrain_fraction` of the budget; then `rounds` times: record states of the latest
  rollouts, fit the error function E on T-step errors between the reference and random
  validation environments (`rollout.error_samples`), and train PPO on D with the
  error-aware observation (s, mu, E(s, pi(s, mu, 0), mu)) (`envs.ErrorAwareVecEnv`).
  The error function's simulation steps count in EAP's budget.

Each method trains in chunks (EAP: pre-training and its rounds; DR and UP: `rounds`
equal chunks) with a checkpoint after each; `resume=True` continues from the last. The
run ends with the zero-shot returns on `test_envs` unseen testing environments (the same
for every method and seed) and writes policy.zip, error_function.pt (EAP), curve.json and
manifest.json.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from fallsafe.errors import FallsafeError
from fallsafe.learn.artifacts import save_model
from fallsafe.learn.critic_state import CriticStateVecEnv, critic_state_size
from fallsafe.learn.ppo import PPOSettings, new_ppo
from fallsafe.learn.reward_scale import (
    restore_return_statistics,
    return_statistics,
    scaled_rewards,
)
from fallsafe.learn.run import TrainingRun
from fallsafe.methods.transfer.config import MAX_RETURN, TransferConfig
from fallsafe.methods.transfer.envs import (
    EnvironmentSet,
    ErrorAwareVecEnv,
    ZeroErrorVecEnv,
    make_vec_env,
    observed_names,
)
from fallsafe.methods.transfer.error import ErrorFunction
from fallsafe.methods.transfer.policy import TransferPolicy
from fallsafe.methods.transfer.rollout import StateRecorder, error_samples, evaluate_returns

ERROR_FUNCTION_STREAM = 7  # any fixed tag: it only has to differ from PPO's own seeding


def error_function_seed(seed: int) -> int:
    """The torch seed of a run's error-function initial weights: from the run's seed, but
    another stream than the one PPO's networks draw from."""
    return int(np.random.SeedSequence([seed, ERROR_FUNCTION_STREAM]).generate_state(1)[0])


def _make_task(config: TransferConfig) -> gym.Env:
    """The run's task with its `task_options`; options the task does not take are refused."""
    try:
        return gym.make(config.task_id, **config.task_options)
    except (TypeError, FallsafeError) as err:
        raise FallsafeError(
            f"task_options {config.task_options}: {err}; expected keyword arguments of "
            f"{config.task_id}"
        ) from None


class _Curve(BaseCallback):
    """A learning-curve row per PPO iteration: steps counted so far, the mean return, and
    how much of the returns' variance the critic explained in the last update."""

    def __init__(self, run: TransferTraining) -> None:
        super().__init__()
        self.run = run

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        episodes = [e["r"] for e in self.model.ep_info_buffer]
        if episodes:
            row = {
                "steps": int(self.model.num_timesteps) + self.run.error_steps,
                "mean_return": float(np.mean(episodes)),
            }
            # the previous update's, still in the logger (written out after the rollouts;
            # none at a chunk's first iteration: learn() starts a new logger)
            explained = self.model.logger.name_to_value.get("train/explained_variance")
            if explained is not None:
                row["explained_variance"] = float(explained)
            self.run.curve.append(row)


class TransferTraining(TrainingRun):
    """One run: `run()` trains to the budget and measures zero-shot transfer."""

    budget = None  # the chunks are cut from total_steps: a resume keeps every setting

    def __init__(self, config: TransferConfig, out: Path, resume: bool = False, log=print):
        super().__init__(config, out, resume, log)
        self.method = f"transfer/{config.method}"
        probe = _make_task(config)
        self.state_dim = probe.observation_space.shape[0]
        self.action_dim = probe.action_space.shape[0]
        self.space = probe.unwrapped.parameter_space()
        self.mu = observed_names("eap", self.space, config.observable)
        self.observed = observed_names(config.method, self.space, config.observable)
        self.mu_dim = len(self.mu)
        privileged = config.critic == "privileged"
        self.critic_dim = critic_state_size(probe) if privileged else 0
        # a task may refuse drawn values that cannot take part (a person nobody can walk)
        admits = getattr(probe.unwrapped, "admits", None)
        self.environments = EnvironmentSet.draw(
            self.space, config.n_train_envs, config.n_validation_envs, config.seed,
            config.reference, admits,
        )  # fmt: skip
        for values in self.environments.rejected:
            log(f"drawn values cannot take part, drawn again: {values}")
        # E's initial weights from the run's seed, not from whatever the process drew before,
        # in a stream of their own: seeded with the seed itself they would be the policy's own
        # initial draws (SB3 seeds torch with it too), and that cost EAP a third of its
        # cart-pole return
        with torch.random.fork_rng():
            torch.manual_seed(error_function_seed(config.seed))
            self.error_fn = ErrorFunction(
                self.state_dim, self.action_dim, self.mu_dim, config.error,
                config.error_size, tuple(config.error_hidden),
            )  # fmt: skip
        self.error_steps = 0  # simulation steps spent on error-function data
        self.error_fits: list[dict[str, float]] = []
        self.chunk = 0
        self.scaler = None  # normalise_reward: the latest environments' reward scaler

    # -- environments and model -------------------------------------------------------
    def chunks(self) -> list[tuple[str, int]]:
        """(kind, PPO steps) of each chunk: 'pretrain', 'round' (EAP) or 'learn'."""
        c = self.config
        batch = c.n_envs * c.n_steps  # PPO learns in whole iterations: round down to them

        def whole(steps: float) -> int:
            return int(steps // batch) * batch

        if c.method != "eap":
            return [("learn", whole(c.total_steps / c.rounds))] * c.rounds
        pretrain = whole(c.total_steps * c.pretrain_fraction)
        if pretrain < batch:  # the first error-function fit needs the states it records
            raise FallsafeError(
                f"total_steps {c.total_steps} x pretrain_fraction {c.pretrain_fraction} "
                f"leaves {pretrain} PPO steps of EAP pre-training; expected at least one PPO "
                f"iteration ({batch}), whose states the first error-function fit starts from: "
                "raise total_steps or pretrain_fraction"
            )
        fit_cost = c.error_samples * 2 * c.horizon
        per_round = whole((c.total_steps - pretrain - c.rounds * fit_cost) / c.rounds)
        if per_round < batch:
            raise FallsafeError(
                f"total_steps {c.total_steps} leaves {per_round} PPO steps per EAP round "
                f"after pre-training and {c.error_samples} error samples per round; expected "
                f"at least one PPO iteration ({batch}): raise total_steps"
            )
        return [("pretrain", pretrain)] + [("round", per_round)] * c.rounds

    def venv_for(self, kind: str):
        """The chunk's environments; with a privileged critic, the critic state appended
        to what the policy observes; with normalise_reward, rewards scaled by the return's
        running spread (carried over from the previous chunk's environments)."""
        c = self.config
        critic = bool(self.critic_dim)
        gamma = PPOSettings.of(c).gamma if c.reward_baseline == "idle" else None
        if kind == "learn":
            venv = make_vec_env(
                c.task_id, self.observed, self.environments.train, c.n_envs, c.seed,
                c.task_options, critic, gamma,
            )  # fmt: skip
        else:
            train = self.environments.train
            choices = [self.environments.reference] if kind == "pretrain" else train
            self.recorder = StateRecorder(
                make_vec_env(
                    c.task_id,
                    self.mu,
                    choices,
                    c.n_envs,
                    c.seed + 1,
                    c.task_options,
                    critic,
                    gamma,
                )  # fmt: skip
            )
            if kind == "pretrain":
                venv = ZeroErrorVecEnv(self.recorder, self.error_fn.error_dim)
            else:
                venv = ErrorAwareVecEnv(
                    self.recorder, self.error_fn, self.mean_action, self.state_dim
                )
        if critic:
            venv = CriticStateVecEnv(venv, self.critic_dim)
        previous = self._return_stats()
        if c.normalise_reward:
            venv = scaled_rewards(venv, PPOSettings.of(c).gamma)
            if previous is not None:
                restore_return_statistics(venv, previous)
        self.scaler = venv if c.normalise_reward else None
        return venv

    def new_model(self, venv) -> PPO:
        c = self.config
        actor_inputs = venv.observation_space.shape[0] - self.critic_dim
        return new_ppo(
            venv, PPOSettings.of(c), c.seed, self.tensorboard_log,
            actor_inputs if self.critic_dim else None,
        )  # fmt: skip

    def controller(self) -> TransferPolicy:
        eap = self.config.method == "eap"
        return TransferPolicy(self.model, self.error_fn if eap else None, self.state_dim)

    def mean_action(self, obs: np.ndarray) -> np.ndarray:
        return self.controller().mean_action(obs)

    # -- the error function ---------------------------------------------------------------
    def fit_error_function(self, rng: np.random.Generator) -> None:
        c = self.config
        states = self.recorder.states
        picks = rng.choice(len(states), size=min(c.error_samples, len(states)), replace=False)
        s0, a0, mu, target = error_samples(
            c.task_id, self.mean_action, [states[i] for i in picks],
            self.environments.validation, self.environments.reference,
            c.horizon, self.error_fn.error_dim, self.state_dim, rng, self.mu,
            options=c.task_options,
        )  # fmt: skip
        self.error_steps += len(picks) * 2 * c.horizon
        fit = {"samples": len(picks), "target_variance": float(np.mean(np.var(target, axis=0)))}
        if self.error_fits:  # the last fit on the new samples: how far E went stale in a round
            before = self.error_fn.predict_error(s0, a0, mu)
            fit["previous_fit_mse"] = float(np.mean((before - target) ** 2))
        fit["mse"] = self.error_fn.fit(s0, a0, mu, target, seed=int(rng.integers(1 << 31)))
        self.error_fits.append(fit)
        stale = f"{fit['previous_fit_mse']:.4g}" if "previous_fit_mse" in fit else "-"
        self.log(
            f"error function: {len(picks)} samples, mse {fit['mse']:.4g} (variance "
            f"{fit['target_variance']:.4g}; the last fit's {stale})"
        )

    # -- checkpoints -----------------------------------------------------------------------
    def save_chunk(self) -> None:
        extra = {
            "chunk": self.chunk,
            "error_steps": self.error_steps,
            "error_fits": self.error_fits,
            "return_stats": self._return_stats(),
        }
        self.save(self.model, extra, {"error_function.pt": self.error_fn.save})

    # -- the run -------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        torch.set_num_threads(1)
        c = self.config
        chunks = self.chunks()
        if self.resume:
            self.chunk = self.read_state()["chunk"]
        kind = chunks[min(self.chunk, len(chunks) - 1)][0]
        venv = self.venv_for(kind)
        if self.resume:
            self.model, state = self.load(PPO, venv)
            self.error_steps, self.error_fits = state["error_steps"], state["error_fits"]
            if self.scaler is not None:
                restore_return_statistics(self.scaler, state["return_stats"])
            if c.method == "eap":
                saved = ErrorFunction.load(self.checkpoint / "error_function.pt")
                self.error_fn.load_state_dict(saved.state_dict())
                if kind == "round":
                    self._record_states(venv)
            self.log(f"resuming at chunk {self.chunk} of {len(chunks)}")
        else:
            self.model = self.new_model(venv)
        rng = np.random.default_rng([c.seed, 99, self.chunk])
        while self.chunk < len(chunks):
            next_kind, steps = chunks[self.chunk]
            if next_kind != kind:  # pre-training done: the error-aware environments now
                recorded = self.recorder.states
                self.model.set_env(self.venv_for(next_kind))
                self.recorder.states = recorded
                kind = next_kind
            if kind == "round":
                self.fit_error_function(rng)
            self.model.learn(steps, callback=_Curve(self), reset_num_timesteps=False)
            self.chunk += 1
            self.save_chunk()
            self.log(
                f"{kind} {self.chunk}/{len(chunks)}: {self.model.num_timesteps} PPO steps "
                f"+ {self.error_steps} error steps"
            )
        return self.finish()

    def _return_stats(self) -> dict[str, float] | None:
        return return_statistics(self.scaler) if self.scaler is not None else None

    def _record_states(self, venv) -> None:
        """A resumed EAP run has no recorded states: roll the policy long enough to record
        what one error-function fit needs (these steps count as error steps)."""
        c = self.config
        steps = -(-c.error_samples // c.n_envs) * self.recorder.every
        obs = venv.reset()
        for _ in range(steps):
            obs, *_ = venv.step(self.model.predict(obs, deterministic=False)[0])
        self.error_steps += steps * c.n_envs

    def finish(self) -> dict[str, Any]:
        c = self.config
        testing = self.environments.testing(c.test_envs)
        self.log(f"zero-shot test on {len(testing)} unseen environments ...")
        metrics = zero_shot_metrics(
            c, self.observed, self.controller().act, testing, self.environments.space.defaults()
        )
        save_model(self.model, self.out / "policy.zip")
        if c.method == "eap":
            self.error_fn.save(self.out / "error_function.pt")
        metrics["error_fits"] = self.error_fits
        return self.write_results(
            f"zero-shot transfer: {c.task}, {c.method}",
            task=c.task_id,
            task_kwargs={**c.task_options, "observed": self.observed},
            algorithm="PPO",
            iterations=self.chunk,
            steps=int(self.model.num_timesteps) + self.error_steps,
            ppo_steps=int(self.model.num_timesteps),
            error_steps=self.error_steps,
            environments={
                "train": self.environments.train,
                "validation": self.environments.validation,
                "reference": self.environments.reference,
                "testing": testing,
                "rejected": self.environments.rejected,
            },
            observed=self.observed,
            metrics=metrics,
        )


def zero_shot_metrics(
    config: TransferConfig,
    observed: list[str],
    act: Callable[[np.ndarray], np.ndarray],
    testing: list[dict[str, float]],
    nominal: dict[str, float],
) -> dict[str, Any]:
    """A policy's zero-shot test: one deterministic episode in each of the `testing`
    environments and one in the `nominal` one, under the run's task options; their
    returns, and the mean over the task's maximum return where it has one."""
    returns = evaluate_returns(
        config.task_id, observed, act, testing, seed=config.seed, options=config.task_options
    )
    nominal_return = evaluate_returns(
        config.task_id, observed, act, [nominal], seed=config.seed, options=config.task_options
    )[0]
    maximum = MAX_RETURN[config.task]
    return {
        "test_returns": returns,
        "test_mean_return": float(np.mean(returns)),
        "test_std_return": float(np.std(returns)),
        "nominal_return": nominal_return,
        "max_return": maximum,
        "test_normalised_return": float(np.mean(returns) / maximum) if maximum else None,
    }
