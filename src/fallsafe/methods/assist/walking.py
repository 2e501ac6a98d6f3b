"""Training the human walking policy (thesis 4.2): PPO on fallsafe/HumanWalk-v0.

One policy for every person: the observation carries the four observable body figures
and, from `body_sampling_from` steps on, every episode draws a new person from the
training ranges (`human.sample_shape`). We chose this over the thesis's one policy per
person because one run on 2 cores costs hours and fifteen would cost days; the fifteen
agents of chapter 5 are `people(15)`'s bodies under this one policy. The first steps
train on the default body only, a curriculum: the gait is learnt before the spread of
bodies is (the switch waits until half the episodes walk to their end).

Runs checkpoint every `checkpoint_every` iterations (model, curve, wall time) and resume
from the last; SB3 logs to the console and to TensorBoard under `<out>/tensorboard`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from fallsafe.bodies import human
from fallsafe.learn.artifacts import (
    load_checkpoint,
    require_same_config,
    run_checkpoint,
    save_checkpoint,
    save_model,
    write_json,
    write_manifest,
)
from fallsafe.learn.vec_env import BatchedVecEnv
from fallsafe.tasks import HUMAN_WALK
from fallsafe.tasks.human_walk import HumanWalk


class WalkingConfig(BaseModel):
    """One training run of the human walking policy."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    total_steps: int = Field(30_000_000, ge=1, description="environment steps (50 Hz)")
    n_envs: int = Field(16, ge=1, le=256, description="env copies stepped in one process")
    n_steps: int = Field(512, ge=8, description="steps per env per iteration")
    minibatch: int = Field(2048, ge=8, description="PPO minibatch size")
    epochs: int = Field(5, ge=1, description="PPO epochs per iteration")
    # lr, gamma and the initial std as run C measured best of three (README).
    learning_rate: float = Field(3e-4, gt=0, description="PPO learning rate")
    gamma: float = Field(0.98, gt=0, le=1, description="discount")
    gae_lambda: float = Field(0.95, gt=0, le=1, description="GAE lambda")
    init_log_std: float = Field(-1.6, description="initial log std of the actions")
    net: list[int] = Field(default_factory=lambda: [128, 128], description="hidden layer widths")
    action_scale: float = Field(0.5, gt=0, description="rad per unit of action")
    episode_seconds: float = Field(10.0, gt=1, description="episode length, s")
    push_max: float = Field(800.0, ge=0, description="largest training push, N (50 ms)")
    extended_observation: bool = Field(
        False, description="phase as (sin, cos) and the previous action observed"
    )
    straight: bool = Field(
        False,
        description="observe the heading and reward facing +x (HumanWalk's `straight`)",
    )
    joint_strength: str = Field(
        "uniform",
        pattern="^(uniform|human)$",
        description="every joint at the torque limit, or human.STRENGTH's profile",
    )
    body_sampling_from: int | None = Field(
        5_000_000, ge=0, description="steps after which each episode draws a new person"
    )
    body_sampling_survival: float = Field(
        0.5, ge=0, le=1, description="...and once this fraction of episodes walk to the end"
    )
    body_widening_steps: int = Field(
        5_000_000, ge=0, description="steps over which drawn bodies widen to the full ranges"
    )
    default_body_envs: int = Field(
        4, ge=0, description="envs that keep the default body once bodies are drawn"
    )
    threads: int | None = Field(None, ge=1, description="physics threads [cores]")
    seed: int = Field(0, ge=0, lt=2**32, description="seed")
    checkpoint_every: int = Field(10, ge=1, description="iterations between checkpoints")


def task_kwargs(config: WalkingConfig, sample_bodies: bool) -> dict[str, Any]:
    return {
        "action_scale": config.action_scale,
        "episode_seconds": config.episode_seconds,
        "push_max": config.push_max,
        "body_sampling": "train" if sample_bodies else "none",
        "extended_observation": config.extended_observation,
        "straight": config.straight,
        "joint_strength": config.joint_strength,
    }


def people(n: int = 15, seed: int = 0, split: str = "train") -> list[dict[str, float]]:
    """The thesis's agents: `n` people from `split`'s ranges (`human.sample_people`)."""
    return human.sample_people(n, seed, split)


class _Progress(BaseCallback):
    def __init__(self, run: WalkingTraining):
        super().__init__()
        self.run = run
        self._returns: np.ndarray | None = None
        self._lengths: np.ndarray | None = None
        self._ended: list[tuple[float, int]] = []

    def _on_step(self) -> bool:
        rewards, dones = self.locals["rewards"], self.locals["dones"]
        if self._returns is None:
            self._returns, self._lengths = np.zeros(len(rewards)), np.zeros(len(rewards), int)
        self._returns += rewards
        self._lengths += 1
        for i in np.flatnonzero(dones):
            self._ended.append((float(self._returns[i]), int(self._lengths[i])))
            self._returns[i], self._lengths[i] = 0.0, 0
        return True

    def _on_rollout_end(self) -> None:
        self.run.end_iteration(self.model, self._ended)
        self._ended = []


class WalkingTraining:
    """One run: `run()` trains to `config.total_steps`, writes policy.zip and manifest.json."""

    def __init__(
        self,
        config: WalkingConfig,
        out: str | Path,
        resume: bool = False,
        log: Callable[[str], None] = print,
        tensorboard: bool = True,
    ):
        self.config = config
        self.out = Path(out)
        self.log = log
        self.tensorboard = tensorboard
        self.checkpoint = run_checkpoint(self.out, resume)
        self.resume = resume
        self.curve: list[dict[str, Any]] = []
        self.iteration = 0
        self.resumed_at: list[int] = []
        self.wall_before = 0.0
        self._start = time.perf_counter()
        self.env: BatchedVecEnv | None = None
        self.bodies_from: int | None = None  # the step at which bodies began to be drawn

    def sample_bodies(self, steps: int) -> bool:
        """Whether the curriculum draws bodies from `steps` on: past `body_sampling_from`
        and once the last iteration's episodes walk to the end often enough."""
        if self.bodies_from is not None:
            return steps >= self.bodies_from
        start = self.config.body_sampling_from
        if start is None or steps < start:
            return False
        recent = self.curve[-1].get("survived", 0.0) if self.curve else 0.0
        return start == 0 or recent >= self.config.body_sampling_survival

    def make_env(self, seed: int) -> BatchedVecEnv:
        kwargs = task_kwargs(self.config, sample_bodies=False)
        env = BatchedVecEnv(
            [lambda: HumanWalk(**kwargs) for _ in range(self.config.n_envs)],
            threads=self.config.threads,
            seed=seed,
        )
        env.max_episode_steps = int(round(self.config.episode_seconds / env.envs[0].dt)) + 1
        return env

    def end_iteration(self, model, ended: list[tuple[float, int]]) -> None:
        self.iteration += 1
        row: dict[str, Any] = {
            "iteration": self.iteration,
            "steps": int(model.num_timesteps),
            "wall_time_s": round(self.wall_time(), 1),
            "episodes": len(ended),
            "bodies_sampled": self.bodies_from is not None,
            "body_spread": float(self.env.envs[-1].body_spread),
        }
        if ended:
            returns, lengths = zip(*ended, strict=True)
            dt = self.env.envs[0].dt
            row.update(
                mean_return=float(np.mean(returns)),
                mean_seconds=float(np.mean(lengths) * dt),
                survived=float(np.mean(np.array(lengths) * dt >= self.config.episode_seconds - dt)),
            )
        self.curve.append(row)
        text = f"iter {self.iteration} steps {row['steps']} ({row['wall_time_s']:.0f} s)"
        if ended:
            text += (
                f" return {row['mean_return']:.1f} walked {row['mean_seconds']:.1f} s "
                f"survived {row['survived']:.0%}"
            )
        if self.bodies_from is not None:
            text += f" body spread {row['body_spread']:.2f}"
        self.log(text)
        if self.iteration % self.config.checkpoint_every == 0:
            self.save_checkpoint(model)
        self._widen_bodies(int(model.num_timesteps))
        if self.bodies_from is None and self.sample_bodies(model.num_timesteps):
            self.bodies_from = int(model.num_timesteps)
            self._draw_bodies()
            self.log(f"from {model.num_timesteps} steps on, episodes draw new bodies")

    def _draw_bodies(self) -> None:
        """The curriculum's switch: from now on most envs draw a new person every episode;
        `default_body_envs` of them keep the default body, whose feet lie outside the
        training range."""
        keep = self.config.default_body_envs
        self.env.set_attr("body_sampling", "train", indices=range(keep, self.config.n_envs))
        self._widen_bodies(self.bodies_from)

    def _widen_bodies(self, steps: int) -> None:
        """The drawn bodies' ranges grow from the default body to the full training ranges
        over `body_widening_steps` (all at once if 0): an abrupt switch to every body
        undid a gait learnt on one (run C: episodes fell from 8.1 s to 1.3 s)."""
        if self.bodies_from is None:
            return
        span = self.config.body_widening_steps
        spread = 1.0 if span == 0 else min(1.0, (steps - self.bodies_from) / span)
        self.env.set_attr("body_spread", float(spread))

    def save_checkpoint(self, model) -> None:
        state = {
            "iteration": self.iteration,
            "num_timesteps": int(model.num_timesteps),
            "curve": self.curve,
            "wall_time_s": self.wall_time(),
            "resumed_at": self.resumed_at,
            "bodies_from": self.bodies_from,
            "config": self.config.model_dump(),
        }
        save_checkpoint(self.checkpoint, model, state)

    def wall_time(self) -> float:
        return self.wall_before + time.perf_counter() - self._start

    def _model(self):
        c = self.config
        if self.resume:
            self.env = self.make_env(c.seed + 7919)
            model, state = load_checkpoint(self.checkpoint, PPO, self.env)
            require_same_config(self.checkpoint, state.get("config", {}), c, "total_steps")
            self.iteration, self.curve = state["iteration"], state["curve"]
            self.resumed_at = [*state.get("resumed_at", []), self.iteration]
            self.wall_before = state["wall_time_s"]
            model.set_random_seed(c.seed + 7919 * len(self.resumed_at))
            self.bodies_from = state.get("bodies_from")
            if self.bodies_from is not None:
                self._draw_bodies()
            self.log(f"resuming at iteration {self.iteration}, {model.num_timesteps} steps")
            return model
        self.env = self.make_env(c.seed)
        if self.sample_bodies(0):
            self.bodies_from = 0
            self._draw_bodies()
        return PPO(
            "MlpPolicy",
            self.env,
            learning_rate=c.learning_rate,
            n_steps=c.n_steps,
            batch_size=c.minibatch,
            n_epochs=c.epochs,
            gamma=c.gamma,
            gae_lambda=c.gae_lambda,
            policy_kwargs={
                "net_arch": list(c.net),
                "log_std_init": c.init_log_std,
                "activation_fn": torch.nn.Tanh,
            },
            tensorboard_log=str(self.out / "tensorboard") if self.tensorboard else None,
            seed=c.seed,
            device="cpu",
            verbose=0,
        )

    def run(self) -> dict[str, Any]:
        torch.set_num_threads(1)
        model = self._model()
        remaining = self.config.total_steps - model.num_timesteps
        if remaining > 0:
            model.learn(
                remaining,
                callback=_Progress(self),
                reset_num_timesteps=False,
                tb_log_name="ppo",
            )
        self.save_checkpoint(model)
        save_model(model, self.out / "policy.zip")
        write_json(self.out / "curve.json", self.curve)
        last = [r for r in self.curve if "mean_return" in r][-5:]
        manifest = {
            "method": "human-walk",
            "task": HUMAN_WALK,
            "task_kwargs": task_kwargs(self.config, self.bodies_from is not None),
            "bodies_from_step": self.bodies_from,
            "algorithm": "PPO",
            "config": self.config.model_dump(),
            "seed": self.config.seed,
            "steps": int(model.num_timesteps),
            "iterations": self.iteration,
            "wall_time_s": self.wall_time(),
            "resumed_at_iterations": self.resumed_at,
            "metrics": {
                "mean_return_last_5": _mean(last, "mean_return"),
                "mean_seconds_last_5": _mean(last, "mean_seconds"),
                "survived_last_5": _mean(last, "survived"),
            },
        }
        write_manifest(self.out, manifest)
        self.env.close()
        return manifest


def _mean(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if key in r]
    return float(np.mean(values)) if values else None
