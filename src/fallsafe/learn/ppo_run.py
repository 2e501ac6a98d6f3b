"""One PPO training run on a `BatchedVecEnv`, on `TrainingRun`'s lifecycle (folder,
checkpoints and resume with the config check, wall clock, curve, manifest): episode
statistics per iteration on the console and in TensorBoard, and the policy. A method
subclasses `PPORun` with its env, its PPO settings and its manifest entries."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import BaseModel
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from fallsafe.errors import FallsafeError
from fallsafe.learn.artifacts import save_model
from fallsafe.learn.ppo import PPOSettings, new_ppo
from fallsafe.learn.reward_scale import (
    restore_return_statistics,
    return_statistics,
    scaled_rewards,
)
from fallsafe.learn.run import TrainingRun
from fallsafe.learn.vec_env import BatchedVecEnv


class _Episodes(BaseCallback):
    """Returns and lengths of the episodes that end in each rollout."""

    def __init__(self, run: PPORun):
        super().__init__()
        self.run = run
        self._returns: np.ndarray | None = None
        self._lengths: np.ndarray | None = None
        self._ended: list[tuple[float, int, bool]] = []

    def _on_step(self) -> bool:
        rewards, dones, infos = self.locals["rewards"], self.locals["dones"], self.locals["infos"]
        if self.run.scaler is not None:  # the task's own rewards, not the scaled ones PPO sees
            rewards = self.run.scaler.get_original_reward()
        if self._returns is None:
            self._returns, self._lengths = np.zeros(len(rewards)), np.zeros(len(rewards), int)
        self._returns += rewards
        self._lengths += 1
        for i in np.flatnonzero(dones):
            fell = not infos[i].get("TimeLimit.truncated", False)
            self._ended.append((float(self._returns[i]), int(self._lengths[i]), fell))
            self._returns[i], self._lengths[i] = 0.0, 0
        return True

    def _on_rollout_end(self) -> None:
        self.run.end_iteration(self.model, self._ended)
        self._ended = []


class PPORun(TrainingRun):
    """`run()` trains to `config.total_steps` and writes policy.zip, curve.json and
    manifest.json into `out`; a checkpoint every `config.checkpoint_every` iterations.

    The config must have total_steps, n_envs, n_steps, minibatch, epochs, learning_rate,
    gamma, gae_lambda, net, init_log_std, threads, seed and checkpoint_every; with a
    `normalise_reward` set, PPO learns from rewards scaled by the return's running spread
    (`fallsafe.learn.reward_scale`; the curve keeps the task's own returns)."""

    task = ""

    def __init__(
        self,
        config: BaseModel,
        out: str | Path,
        resume: bool = False,
        log: Callable[[str], None] = print,
        tensorboard: bool = True,
    ):
        super().__init__(config, out, resume, log)
        self.tensorboard = tensorboard
        self.env: BatchedVecEnv | None = None
        self.scaler: VecNormalize | None = None  # normalise_reward: the env PPO steps

    # --- what a method provides ---------------------------------------------------------
    def make_env(self, seed: int) -> BatchedVecEnv:
        raise NotImplementedError

    def task_kwargs(self) -> dict[str, Any]:
        """The task's arguments, as the manifest records them."""
        return {}

    def manifest_extra(self) -> dict[str, Any]:
        return {}

    def iteration_row(self, row: dict[str, Any], ended: list[tuple[float, int, bool]]) -> str:
        """Add the method's own figures to this iteration's curve row; text for its line."""
        return ""

    def after_iteration(self, model) -> None:
        """Called after each iteration's row and checkpoint (a curriculum's step)."""

    def state_extra(self) -> dict[str, Any]:
        """The method's own state, saved with each checkpoint."""
        return {}

    def restore(self, state: dict[str, Any]) -> None:
        """Take back `state_extra` from a checkpoint, on a resume."""

    def on_new_model(self) -> None:
        """Called once a fresh run's env exists, before training starts."""

    def metrics(self, last: list[dict[str, Any]]) -> dict[str, Any]:
        """The manifest's metrics from the curve's last 5 rows."""
        return {
            "mean_return_last_5": _mean(last, "mean_return"),
            "fell_last_5": _mean(last, "fell"),
        }

    # --- lifecycle ----------------------------------------------------------------------
    def end_iteration(self, model, ended: list[tuple[float, int, bool]]) -> None:
        self.iteration += 1
        row: dict[str, Any] = {
            "iteration": self.iteration,
            "steps": int(model.num_timesteps),
            "wall_time_s": round(self.wall_time(), 1),
            "episodes": len(ended),
        }
        text = f"iter {self.iteration} steps {row['steps']} ({row['wall_time_s']:.0f} s)"
        if ended:
            returns, lengths, fell = zip(*ended, strict=True)
            row.update(
                mean_return=float(np.mean(returns)),
                mean_seconds=float(np.mean(lengths) * self.env.envs[0].dt),
                fell=float(np.mean(fell)),
            )
            text += f" return {row['mean_return']:.1f} fell {row['fell']:.0%}"
        text += self.iteration_row(row, ended)
        self.curve.append(row)
        self.log(text)
        if model.logger is not None:
            for key in ("mean_return", "fell"):
                if key in row:
                    model.logger.record(f"fallsafe/{key}", row[key])
        if self.iteration % self.config.checkpoint_every == 0:
            self.save_checkpoint(model)
        self.after_iteration(model)

    def save_checkpoint(self, model) -> None:
        state = {"num_timesteps": int(model.num_timesteps), **self.state_extra()}
        if self.scaler is not None:
            state["return_stats"] = return_statistics(self.scaler)
        self.save(model, state)

    def _learning_env(self) -> BatchedVecEnv | VecNormalize:
        """What PPO steps: the env, or with normalise_reward the env with scaled rewards."""
        if not getattr(self.config, "normalise_reward", False):
            return self.env
        self.scaler = scaled_rewards(self.env, self.config.gamma)
        return self.scaler

    def _model(self) -> PPO:
        c = self.config
        if self.resume:
            self.env = self.make_env(c.seed + 7919)
            model, state = self.load(PPO, self._learning_env())
            if self.scaler is not None:
                restore_return_statistics(self.scaler, state["return_stats"])
            model.set_random_seed(c.seed + 7919 * len(self.resumed_at))
            self.restore(state)
            self.log(f"resuming at iteration {self.iteration}, {model.num_timesteps} steps")
            return model
        self.env = self.make_env(c.seed)
        self.on_new_model()
        model = new_ppo(
            self._learning_env(),
            PPOSettings.of(c),
            c.seed,
            self.tensorboard_log if self.tensorboard else None,
        )
        if getattr(c, "init_policy", None):
            start_from(model, c.init_policy)
            self.log(f"starting from the weights of {c.init_policy}")
        return model

    def run(self) -> dict[str, Any]:
        torch.set_num_threads(1)
        model = self._model()
        remaining = self.config.total_steps - model.num_timesteps
        if remaining > 0:
            model.learn(
                remaining,
                callback=_Episodes(self),
                reset_num_timesteps=False,
                tb_log_name="ppo",
            )
        self.save_checkpoint(model)
        save_model(model, self.out / "policy.zip")
        last = [r for r in self.curve if "mean_return" in r][-5:]
        manifest = self.write_results(
            f"{self.method} (PPO)",
            task=self.task,
            task_kwargs=self.task_kwargs(),
            algorithm="PPO",
            steps=int(model.num_timesteps),
            metrics=self.metrics(last),
            **self.manifest_extra(),
        )
        self.env.close()
        return manifest


def start_from(model: PPO, source: str | Path) -> None:
    """Give `model` the policy and value weights of `source`: a run folder (its policy.zip,
    else its last checkpoint), a policy file, or a shipped policy's name."""
    from fallsafe.policies import folder_of

    path = folder_of(source)
    for candidate in (path, path / "policy.zip", path / "checkpoint" / "model.zip"):
        if candidate.is_file():
            break
    else:
        raise FallsafeError(
            f"init_policy '{source}': no policy.zip or checkpoint/model.zip to start from"
        )
    try:
        model.set_parameters(str(candidate), exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError) as err:
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise FallsafeError(
            f"init_policy '{source}': its weights do not fit this run's policy (same "
            f"observation, action and net expected): {first}"
        ) from None


def _mean(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if key in r]
    return float(np.mean(values)) if values else None
