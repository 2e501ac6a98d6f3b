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

from pathlib import Path
from typing import Any

import numpy as np

from fallsafe.bodies import human
from fallsafe.learn.ppo_run import PPORun
from fallsafe.learn.vec_env import BatchedVecEnv
from fallsafe.methods.assist.config import WalkingConfig
from fallsafe.tasks import HUMAN_WALK
from fallsafe.tasks.human_walk import HumanWalk


def task_kwargs(config: WalkingConfig, sample_bodies: bool) -> dict[str, Any]:
    return {
        "action_scale": config.action_scale,
        "episode_seconds": config.episode_seconds,
        "push_max": config.push_max,
        "body_sampling": "train" if sample_bodies else "none",
        "dynamics_sampling": config.dynamics_sampling if sample_bodies else "none",
        "extended_observation": config.extended_observation,
        "straight": config.straight,
        "joint_strength": config.joint_strength,
        **({"person": dict(config.person)} if config.person else {}),
    }


def people(n: int = 15, seed: int = 0, split: str = "train") -> list[dict[str, float]]:
    """The thesis's agents: `n` people from `split`'s ranges (`human.sample_people`)."""
    return human.sample_people(n, seed, split)


class WalkingTraining(PPORun):
    """One run: `run()` trains to `config.total_steps`, writes policy.zip and manifest.json.

    On `PPORun`'s lifecycle, with the body curriculum: from `body_sampling_from` steps on
    (once episodes walk to their end often enough) most envs draw a new person each
    episode, from ranges that widen over `body_widening_steps`."""

    method = "human-walk"
    task = HUMAN_WALK

    def __init__(self, config: WalkingConfig, out: str | Path, resume: bool = False, **kw):
        super().__init__(config, out, resume, **kw)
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

    def task_kwargs(self) -> dict[str, Any]:
        return task_kwargs(self.config, self.bodies_from is not None)

    def iteration_row(self, row: dict[str, Any], ended: list[tuple[float, int, bool]]) -> str:
        row.update(
            bodies_sampled=self.bodies_from is not None,
            body_spread=float(self.env.envs[-1].body_spread),
        )
        text = ""
        if ended:
            dt = self.env.envs[0].dt
            lengths = np.array([length for _, length, _ in ended])
            row["survived"] = float(np.mean(lengths * dt >= self.config.episode_seconds - dt))
            text = f" walked {row['mean_seconds']:.1f} s survived {row['survived']:.0%}"
        if self.bodies_from is not None:
            text += f" body spread {row['body_spread']:.2f}"
        return text

    def after_iteration(self, model) -> None:
        self._widen_bodies(int(model.num_timesteps))
        if self.bodies_from is None and self.sample_bodies(model.num_timesteps):
            self.bodies_from = int(model.num_timesteps)
            self._draw_bodies(self.bodies_from)
            self.log(f"from {model.num_timesteps} steps on, episodes draw new bodies")

    def on_new_model(self) -> None:
        if self.sample_bodies(0):
            self.bodies_from = 0
            self._draw_bodies(0)

    def state_extra(self) -> dict[str, Any]:
        return {"bodies_from": self.bodies_from}

    def restore(self, state: dict[str, Any]) -> None:
        self.bodies_from = state.get("bodies_from")
        if self.bodies_from is not None:
            self._draw_bodies(int(state["num_timesteps"]))

    def metrics(self, last: list[dict[str, Any]]) -> dict[str, Any]:
        return {
            "mean_return_last_5": _mean(last, "mean_return"),
            "mean_seconds_last_5": _mean(last, "mean_seconds"),
            "survived_last_5": _mean(last, "survived"),
        }

    def manifest_extra(self) -> dict[str, Any]:
        return {"bodies_from_step": self.bodies_from}

    def _draw_bodies(self, steps: int) -> None:
        """The curriculum's switch: from now on most envs draw a new person every episode;
        `default_body_envs` of them keep the default body, whose feet lie outside the
        training range. The spread is the one at `steps` (a resumed run's, not 0)."""
        keep = self.config.default_body_envs
        drawn = range(keep, self.config.n_envs)
        self.env.set_attr("body_sampling", "train", indices=drawn)
        self.env.set_attr("dynamics_sampling", self.config.dynamics_sampling, indices=drawn)
        self._widen_bodies(steps)

    def _widen_bodies(self, steps: int) -> None:
        """The drawn bodies' ranges grow from the default body to the full training ranges
        over `body_widening_steps` (all at once if 0): an abrupt switch to every body
        undid a gait learnt on one (episodes fell from 8.1 s to 1.3 s)."""
        if self.bodies_from is None:
            return
        span = self.config.body_widening_steps
        spread = 1.0 if span == 0 else min(1.0, (steps - self.bodies_from) / span)
        self.env.set_attr("body_spread", float(spread))


def _mean(rows: list[dict[str, Any]], key: str) -> float | None:
    values = [r[key] for r in rows if key in r]
    return float(np.mean(values)) if values else None
