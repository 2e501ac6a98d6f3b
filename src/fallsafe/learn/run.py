"""The lifecycle every method's training run shares.

`TrainingRun` owns the run folder (checked before any work, locked while the run writes
it, refused when it holds an earlier run's checkpoint unless resuming), the wall clock
across resumes, the learning curve, checkpoints that carry the config (a resume under
other settings is refused; only the run's `budget` setting may grow), and at the end
curve.json, curve.png and manifest.json with the fields every manifest has. A method
subclasses it (PPO methods through `fallsafe.learn.ppo_run.PPORun`) and adds its loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from fallsafe.learn.artifacts import (
    load_checkpoint,
    read_checkpoint_state,
    require_same_config,
    run_checkpoint,
    save_checkpoint,
    versions,
    write_manifest,
)
from fallsafe.report.curve_plot import write_curve


class TrainingRun:
    """One training run of `config` into `out`; see the module's docstring."""

    #: the manifest's method
    method = ""
    #: the one setting a resume may change (a longer run), or None for none
    budget: str | None = "total_steps"
    #: settings of how the run uses the machine, which a resume may change too: the
    #: results do not depend on them (BatchedVecEnv steps the same with any threads)
    machine_settings = ("threads", "workers")

    def __init__(
        self,
        config: BaseModel,
        out: str | Path,
        resume: bool = False,
        log: Callable[[str], None] = print,
    ):
        self.config = config
        self.out = Path(out)
        self.log = log
        self.resume = resume
        self.checkpoint = self.claim_folder(resume)
        self.curve: list[dict[str, Any]] = []
        self.iteration = 0
        self.resumed_at: list[int] = []  # iterations at which a killed run was resumed
        self.wall_before = 0.0
        self._start = time.perf_counter()
        # The code that runs this (re)start: a resumed run may have run on several.
        self.code = [versions()]

    def claim_folder(self, resume: bool) -> Path:
        """Check and lock the run folder; the checkpoint folder in it."""
        return run_checkpoint(self.out, resume)

    @property
    def tensorboard_log(self) -> str:
        """The run's TensorBoard folder (SB3's `tensorboard_log`)."""
        return str(self.out / "tensorboard")

    def wall_time(self) -> float:
        """Seconds this run has trained, over all its resumes."""
        return self.wall_before + time.perf_counter() - self._start

    # --- checkpoints ----------------------------------------------------------------------
    def run_state(self, **extra: Any) -> dict[str, Any]:
        """What every checkpoint holds (iteration, curve, config, wall time, resumes)."""
        return {
            "iteration": self.iteration,
            "curve": self.curve,
            "config": self.config.model_dump(mode="json"),
            "wall_time_s": self.wall_time(),
            "resumed_at": self.resumed_at,
            "code": self.code,
            **extra,
        }

    def save(
        self,
        model,
        extra: Mapping[str, Any] | None = None,
        files: Mapping[str, Callable[[Path], None]] | None = None,
    ) -> None:
        """A checkpoint of `model` with `run_state` and the method's `extra` state; `files`
        maps further file names to their writers."""
        save_checkpoint(self.checkpoint, model, self.run_state(**(extra or {})), files)

    def check_config(self, state: Mapping[str, Any]) -> None:
        """Refuse a resume whose settings differ from the checkpoint's (but `budget`)."""
        machine = [k for k in self.machine_settings if k in type(self.config).model_fields]
        require_same_config(
            self.checkpoint, state.get("config", {}), self.config, self.budget, machine
        )

    def read_state(self) -> dict[str, Any]:
        """The checkpoint's state, checked against this run's config, before any model is
        loaded (a method that must know its stage first)."""
        state = read_checkpoint_state(self.checkpoint / "state.json")
        self.check_config(state)
        return state

    def load(self, algorithm_cls, env) -> tuple[Any, dict[str, Any]]:
        """The checkpoint's model (on `env`) and state, its common fields taken back."""
        model, state = load_checkpoint(self.checkpoint, algorithm_cls, env, self.check_config)
        self.restore_run_state(state)
        return model, state

    def restore_run_state(self, state: Mapping[str, Any]) -> None:
        self.iteration = int(state.get("iteration", 0))
        self.curve = list(state.get("curve", []))
        self.resumed_at = [*state.get("resumed_at", []), self.iteration]
        self.wall_before = float(state.get("wall_time_s", 0.0))
        self.code = [*state.get("code", []), *self.code[-1:]]

    # --- the end --------------------------------------------------------------------------
    def write_results(self, title: str, **manifest: Any) -> dict[str, Any]:
        """curve.json and curve.png, then manifest.json: the method, config, seed, iterations,
        wall time and resumes, and what the method adds (`steps` and `metrics` at least)."""
        write_curve(self.out, self.curve, title)
        full = {
            "method": self.method,
            "config": self.config.model_dump(mode="json"),
            "seed": self.config.seed,
            "iterations": self.iteration,
            "wall_time_s": self.wall_time(),
            "resumed_at_iterations": self.resumed_at,
            **manifest,
        }
        if len(self.code) > 1:  # resumed: the versions each part of the run ran on
            full["versions_at_each_start"] = self.code
        write_manifest(self.out, full, code=self.code[0])
        return full
