"""A study of many training runs: one method, a grid of settings (methods x seeds x
anything its config has) and further single runs (ablations), each trained into its own
folder through the executor (local processes, or Ray with `ray`), then one results table.

A sweep resumes: a run whose folder holds a finished manifest with the same settings is
read, not retrained; one with a checkpoint continues from it; the rest start. A run that
fails is reported in the table and the others go on.

    from fallsafe.sweep import SweepConfig, run_sweep
    sweep = SweepConfig(method="balance", settings={"total_steps": 100_000},
                        grid={"method": ["naive", "adaptive"], "seed": [0, 1, 2]})
    table = run_sweep(sweep, "runs/balance-sweep", workers=2)
"""

from __future__ import annotations

import itertools
import json
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from fallsafe.errors import FallsafeError
from fallsafe.evaluate.config import validation_message
from fallsafe.evaluate.executor import run_jobs
from fallsafe.files import write_json
from fallsafe.learn.artifacts import checkpoint_exists
from fallsafe.methods import TRAINERS
from fallsafe.policies import HEADLINE, metric


class SweepConfig(BaseModel):
    """What a sweep trains and what its table shows."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    method: str = Field(description=f"the method to train: {', '.join(TRAINERS)}")
    settings: dict[str, Any] = Field(
        default_factory=dict, description="settings every run shares (the method's config)"
    )
    grid: dict[str, list[Any]] = Field(
        default_factory=dict, description="setting -> values: a run for every combination"
    )
    runs: list[dict[str, Any]] = Field(
        default_factory=list, description="further runs, each settings on top of `settings`"
    )
    metrics: list[str] | None = Field(
        None, description="dotted manifest metrics in the table [the method's headline ones]"
    )

    @model_validator(mode="after")
    def _known(self) -> SweepConfig:
        if self.method not in TRAINERS:
            raise ValueError(f"method '{self.method}': expected one of {', '.join(TRAINERS)}")
        for key, values in self.grid.items():
            if not values:
                raise ValueError(f"grid.{key}: no values; expected a list of at least one")
        if not self.grid and not self.runs:
            raise ValueError("a sweep needs a grid or runs: nothing to train")
        return self

    def run_settings(self) -> list[dict[str, Any]]:
        """Each run's own settings (a grid combination, then each further run)."""
        keys = list(self.grid)
        combos = [dict(zip(keys, v, strict=True)) for v in itertools.product(*self.grid.values())]
        return (combos if self.grid else []) + [dict(r) for r in self.runs]

    def table_metrics(self) -> list[str]:
        return list(self.metrics) if self.metrics is not None else list(HEADLINE[self.method])


def _load(path: str) -> Any:
    module, _, name = path.partition(":")
    return getattr(import_module(module), name)


def run_name(own: dict[str, Any]) -> str:
    """A run's folder name from its own settings: `method-adaptive_seed-0` (a list's values
    joined by +)."""

    def text(value: Any) -> str:
        if isinstance(value, list | tuple):
            return "+".join(map(text, value))
        return json.dumps(value, sort_keys=True) if isinstance(value, dict) else str(value)

    name = "_".join(f"{k}-{text(v)}" for k, v in own.items())
    return re.sub(r"[^A-Za-z0-9._+=-]+", "", name) or "run"


@dataclass(frozen=True)
class _Run:
    method: str
    settings: dict[str, Any]
    folder: str


def _train(job: _Run) -> dict[str, Any]:
    """Train (or resume, or read) one run; its manifest's metrics or its failure."""
    try:
        return _train_or_read(job)
    except Exception as err:  # one run's failure is the table's to report, not the sweep's
        return {"status": f"failed: {type(err).__name__}: {err}"}


def same_settings(config: BaseModel, saved: Any) -> bool:
    """Whether a finished run's saved config is `config`: read through `config`'s model, so
    that a setting added since the run, at its default, does not make the run stale."""
    if not isinstance(saved, dict):
        return False
    try:
        return type(config)(**saved).model_dump(mode="json") == config.model_dump(mode="json")
    except ValidationError:
        return False


def _train_or_read(job: _Run) -> dict[str, Any]:
    config_path, trainer_path = TRAINERS[job.method]
    config = _load(config_path)(**job.settings)
    folder = Path(job.folder)
    manifest_file = folder / "manifest.json"
    if manifest_file.is_file():
        manifest = json.loads(manifest_file.read_text())
        if same_settings(config, manifest.get("config")):
            return {"status": "done", "manifest": manifest}
    resume = checkpoint_exists(folder / "checkpoint")
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "train.log", "a") as log_file:

        def log(line: str) -> None:
            print(line, file=log_file, flush=True)

        try:
            manifest = _load(trainer_path)(config, folder, resume=resume, log=log).run()
        except Exception as err:
            log(f"failed: {type(err).__name__}: {err}")
            raise
    return {"status": "resumed" if resume else "trained", "manifest": manifest}


def run_sweep(
    sweep: SweepConfig,
    out: str | Path,
    workers: int | None = None,
    ray: str | None = None,
    log: Callable[[str], None] = print,
) -> dict[str, Any]:
    """Train every run of `sweep` under `out` and write `out`/sweep.json: each run's
    settings, folder, status and metrics, and per group of runs that differ only in their
    seed the mean, spread and count of each metric. Returns that table."""
    out = Path(out)
    config_class = _load(TRAINERS[sweep.method][0])
    jobs, names = [], []
    for own in sweep.run_settings():
        settings = {**sweep.settings, **own}
        try:
            config_class(**settings)  # every run's settings checked before any trains
        except ValidationError as err:
            raise FallsafeError(
                f"sweep run {own}: {validation_message(err, config_class)}"
            ) from None
        name = run_name(own)
        if name in names:
            raise FallsafeError(f"sweep run {own}: two runs would share the folder '{name}'")
        names.append(name)
        jobs.append(_Run(sweep.method, settings, str(out / name)))
    out.mkdir(parents=True, exist_ok=True)
    keys = sweep.table_metrics()
    log(f"sweep: {len(jobs)} runs of {sweep.method} -> {out} (logs: <run>/train.log)")
    start = time.perf_counter()
    rows = []
    results = run_jobs(_train, jobs, workers, ray)
    for own, job in zip(sweep.run_settings(), jobs, strict=True):
        try:
            result = next(results)
        except StopIteration:  # the pool broke (see below): the runs not reported failed
            result = {"status": "failed: the worker pool stopped before this run"}
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as err:  # a worker died (out of memory, a crash): the rest go on
            result = {"status": f"failed: {type(err).__name__}: {err}"}
            results = iter(())
        manifest = result.get("manifest", {})
        values = {k: metric(manifest.get("metrics", {}), k) for k in keys}
        rows.append(
            {
                "run": Path(job.folder).name,
                "settings": own,
                "folder": job.folder,
                "status": result["status"],
                "wall_time_s": manifest.get("wall_time_s"),
                "metrics": values,
            }
        )
        shown = ", ".join(f"{k} {_text(v)}" for k, v in values.items())
        log(f"  {rows[-1]['run']}: {result['status']}" + (f", {shown}" if manifest else ""))
    for _ in results:  # every run reported: the pool ends as a finished one
        pass
    table = {
        "sweep": sweep.model_dump(mode="json"),
        "runs": rows,
        "groups": _groups(rows, keys),
        "wall_time_s": time.perf_counter() - start,
    }
    write_json(out / "sweep.json", table)
    for group in table["groups"]:
        shown = ", ".join(
            f"{k} {_text(s['mean'])} +/- {_text(s['std'])}" for k, s in group["metrics"].items()
        )
        log(f"{group['group'] or 'all'} ({group['runs']} runs): {shown}")
    return table


def _groups(rows: list[dict[str, Any]], keys: list[str]) -> list[dict[str, Any]]:
    """Rows that differ only in their seed, with each metric's mean, std and count."""
    groups: dict[str, tuple[str, list[dict[str, Any]]]] = {}
    for row in rows:
        own = {k: v for k, v in row["settings"].items() if k != "seed"}
        key = json.dumps(own, sort_keys=True)
        groups.setdefault(key, (run_name(own) if own else "", []))[1].append(row)
    out = []
    for name, members in groups.values():
        stats = {}
        for key in keys:
            values = [r["metrics"][key] for r in members]
            values = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
            stats[key] = {
                "mean": float(np.mean(values)) if values else None,
                "std": float(np.std(values)) if values else None,
                "n": len(values),
            }
        out.append({"group": name, "runs": len(members), "metrics": stats})
    return out


def _text(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
