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
    for key, value in _flat(data.get("metrics", {})):
        print(f"metrics.{key}: {value}")
    print(f"folder: {policies.shipped(name)}")
    if data.get("task") and not str(data.get("method", "")).startswith("transfer"):
        print(f"use: fallsafe evaluate region --controller {name}")
    print(f'python: fallsafe.policies.load("{name}")')


def _flat(value, prefix: str = ""):
    """(dotted key, text) for every leaf; lists of more than 8 entries as their length."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _flat(item, f"{prefix}{key}." if prefix or key else "")
        return
    key = prefix.rstrip(".")
    if isinstance(value, list) and (len(value) > 8 or any(isinstance(v, list) for v in value)):
        yield key, f"[{len(value)} entries]"
    elif isinstance(value, list):
        items = (f"{v:.4g}" if isinstance(v, float) else str(v) for v in value)
        yield key, "[" + ", ".join(items) + "]"
    elif isinstance(value, float):
        yield key, f"{value:.4g}"
    else:
        yield key, json.dumps(value)
