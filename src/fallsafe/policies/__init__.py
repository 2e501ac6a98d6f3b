"""Policies fallsafe ships, each produced by its own `fallsafe train ...` command and kept
with the manifest that reproduces it (config, seed, steps, wall time, versions, metrics).

A shipped policy is named by its folder here, e.g. `balance/postural-adaptive`:
`names()` lists them, `card(name)` reads its manifest, `load(name)` returns it ready to
act, and `fallsafe evaluate region --controller NAME` runs it on the task and task
arguments its manifest names.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from importlib.resources import files
from pathlib import Path
from typing import Any

from fallsafe.errors import FallsafeError

#: the file that makes a folder a shipped policy: a training manifest or a predictor card
CARDS = ("manifest.json", "predictor.json")
#: metrics `summary` shows first, by method
HEADLINE = {
    "balance": ("region.area_N2", "success_rate_last_5"),
    "human-walk": ("survived_last_5", "mean_seconds_last_5"),
    "falling": ("policy_mean_reward", "dp_mean_reward"),
    "fall-predictor": ("cv_accuracy",),
    "relay": ("success_rate", "mean_return"),
    "transfer": ("test_normalised_return", "test_mean_return"),
    "recovery": ("fell_last_5", "mean_return_last_5"),
}


def _root() -> Path:
    return Path(str(files(__name__)))


def names() -> list[str]:
    """Every shipped policy's name, sorted."""
    root = _root()
    found = {p.parent for card in CARDS for p in root.glob(f"*/*/{card}")}
    return sorted(p.relative_to(root).as_posix() for p in found)


def shipped(name: str) -> Path:
    """The folder of a shipped policy, e.g. `balance/postural-adaptive`."""
    folder = _root() / name
    if ".." in Path(name).parts or not any((folder / card).is_file() for card in CARDS):
        raise FallsafeError(f"no shipped policy '{name}'; expected one of: {', '.join(names())}")
    return folder


def folder_of(name_or_path: str | Path) -> Path:
    """A shipped policy's folder for its name, else the path as given (a user's file or run
    folder of the same name wins over a shipped name)."""
    path = Path(name_or_path)
    return (
        shipped(str(name_or_path)) if not path.exists() and is_shipped(str(name_or_path)) else path
    )


def is_shipped(name: str) -> bool:
    """Whether `name` names a shipped policy (and not, say, a file of the user's)."""
    return name in names()


def card(name: str) -> dict[str, Any]:
    """The policy's manifest (or a predictor's card): method, task, task_kwargs, config,
    seed, steps, wall time, versions, metrics."""
    folder = shipped(name)
    path = next(folder / c for c in CARDS if (folder / c).is_file())
    data = json.loads(path.read_text())
    if not isinstance(data, dict):
        raise FallsafeError(f"shipped policy '{name}': {path.name} is not a JSON object")
    return data


def task(name: str) -> tuple[str, dict[str, Any]]:
    """The gymnasium id and task arguments the policy was trained on."""
    data = card(name)
    if not data.get("task"):
        raise FallsafeError(
            f"shipped policy '{name}' ({data.get('method')}) does not act on a gymnasium task"
        )
    return data["task"], dict(data.get("task_kwargs") or {})


def task_of(controller: str) -> tuple[str, dict[str, Any]] | None:
    """The task and task arguments a controller was trained on, when it is a shipped name
    or a run folder whose manifest.json names its task; None otherwise."""
    if is_shipped(controller) and not Path(controller).exists():
        return task(controller)
    if not (Path(controller) / "manifest.json").is_file():
        return None
    from fallsafe.learn.artifacts import read_manifest

    data = read_manifest(Path(controller))
    if data.get("task") is None:
        return None
    return data["task"], dict(data.get("task_kwargs") or {})


def metric(metrics: dict[str, Any], dotted: str) -> Any:
    """A manifest metric by its dotted key (`region.area_N2`), or None if absent."""
    value: Any = metrics
    for key in dotted.split("."):
        if not isinstance(value, dict) or key not in value:
            return None
        value = value[key]
    return value


def metric_rows(
    metrics: dict[str, Any], skip: Callable[[str, Any], bool] | None = None
) -> list[tuple[str, str]]:
    """(dotted key, text) for every leaf of `metrics`, as a table or the console shows
    them: numbers to 4 figures, lists of more than 8 or nested entries as their count.
    An entry for which `skip(key, value)` holds is left out with all below it."""
    rows: list[tuple[str, str]] = []

    def walk(value: Any, prefix: str) -> None:
        if isinstance(value, dict):
            for key, item in value.items():
                if skip is None or not skip(key, item):
                    walk(item, f"{prefix}{key}.")
            return
        rows.append((prefix.rstrip("."), _text(value)))

    walk(metrics, "")
    return rows


def _text(value: Any) -> str:
    if isinstance(value, list):
        if len(value) > 8 or any(isinstance(v, list | dict) for v in value):
            return f"[{len(value)} values]"
        return "[" + ", ".join(_text(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.0f}" if abs(value) >= 1e4 else f"{value:.4g}"
    return value if isinstance(value, str) else json.dumps(value)


def summary(name: str) -> str:
    """One line: method, task, steps and the method's headline metrics."""
    data = card(name)
    method = str(data.get("method", "?"))
    family = method.split("/")[0]  # transfer/eap -> transfer, relay-auto -> relay
    keys = HEADLINE.get("relay" if family.startswith("relay") else family, ())
    parts = [method, data.get("task") or "-"]
    if data.get("steps"):
        parts.append(f"{data['steps']:,} steps")
    for key in keys:
        value = metric(data.get("metrics", {}), key)
        if isinstance(value, float):
            parts.append(f"{key} {value:.3g}")
        elif value is not None:
            parts.append(f"{key} {value}")
    return ", ".join(str(p) for p in parts)


def load(name: str) -> Any:
    """The shipped policy, ready to act:

    - SB3 policies (balance, walking, recovery): a `PolicyController`, `act(obs) -> action`;
    - relay graphs: a `RelayController` (`reset()` per episode, `act(obs)`);
    - transfer policies: a `TransferPolicy` whose `act` takes observations with the
      observed parameters mu appended (`card(name)["observed"]` names them);
    - the falling mixture: a `MixtureOfActorCritics`, `act(net.observe(state, model), allowed)`;
    - fall predictors: a `FallPredictor`, `reset()` then `update(reading) -> bool`.
    """
    folder = shipped(name)
    if (folder / "predictor.json").is_file():
        from fallsafe.methods.assist.predictor import FallPredictor

        return FallPredictor.load(folder)
    if (folder / "graph.json").is_file():
        from fallsafe.methods.relay.graph import RelayController, RelayGraph

        return RelayController(RelayGraph.load(folder))
    if (folder / "policy.pt").is_file():
        from fallsafe.methods.falling.mixture import MixtureOfActorCritics

        return MixtureOfActorCritics.load(folder / "policy.pt")
    if str(card(name).get("method", "")).startswith("transfer"):
        from fallsafe.methods.transfer.policy import TransferPolicy

        return TransferPolicy.load(folder)[0]
    from fallsafe.learn.policy import load_policy

    return load_policy(folder)
