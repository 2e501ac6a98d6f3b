"""`fallsafe policies`: the policies fallsafe ships, by name."""

from __future__ import annotations

import json

import typer

policies_app = typer.Typer(
    help="The policies fallsafe ships. Example: fallsafe policies show balance/postural-adaptive",
    no_args_is_help=True,
)


@policies_app.command("list")
def list_policies() -> None:
    """Every shipped policy's name and one line about it (method, task, steps, metrics)."""
    from fallsafe import policies

    for name in policies.names():
        print(f"{name:28s} {policies.summary(name)}")


@policies_app.command("show")
def show(name: str = typer.Argument(..., help="a name from `fallsafe policies list`")) -> None:
    """A shipped policy's manifest (the metrics' long lists left out), its folder, and how
    to use it."""
    from fallsafe import policies

    data = policies.card(name)
    keep = ("method", "task", "task_kwargs", "algorithm", "seed", "steps", "wall_time_s")
    for key in keep:
        if key in data:
            print(f"{key}: {json.dumps(data[key])}")
    for key, value in policies.metric_rows(data.get("metrics", {})):
        print(f"metrics.{key}: {value}")
    print(f"folder: {policies.shipped(name)}")
    if data.get("task") and not str(data.get("method", "")).startswith("transfer"):
        print(f"use: fallsafe evaluate region --controller {name}")
    print(f'python: fallsafe.policies.load("{name}")')
