"""`fallsafe sweep SPEC.yaml`: many training runs of one method and one results table."""

from __future__ import annotations

from pathlib import Path

import typer

from fallsafe.cores import MAX_WORKERS
from fallsafe.errors import FallsafeError


def sweep_command(
    spec: Path = typer.Argument(..., help="YAML: method, settings, grid, runs, metrics"),
    out: Path = typer.Option(..., help="folder of the runs and sweep.json"),
    workers: int | None = typer.Option(
        None, help=f"runs trained at a time on this machine, 1-{MAX_WORKERS} [every core]"
    ),
    ray: str | None = typer.Option(
        None, help="'local' (a private Ray cluster), 'auto' or HOST:PORT: train the runs there"
    ),
) -> None:
    """Train every run of a sweep (a grid of settings, such as methods x seeds, plus single
    runs) into OUT/<run>/, each logging to OUT/<run>/train.log, and write OUT/sweep.json:
    every run's settings, status and metrics, and the mean and spread over seeds. Run it
    again to resume: finished runs are read, killed ones continue from their checkpoint.

    Example spec (docs/sweeps.md):

        method: balance
        settings: {problem: postural, total_steps: 200000}
        grid: {method: [naive, uniform, adaptive], seed: [0, 1, 2]}
    """
    from pydantic import ValidationError

    from fallsafe.cli.region import _read_yaml
    from fallsafe.evaluate.config import validation_message
    from fallsafe.sweep import SweepConfig, run_sweep

    try:
        sweep = SweepConfig(**_read_yaml(spec))
    except ValidationError as err:
        raise FallsafeError(f"sweep '{spec}': {validation_message(err, SweepConfig)}") from None
    run_sweep(sweep, out, workers=workers, ray=ray)
