"""What every benchmark writes beside its figures (the machine, versions and command), and
the `--set KEY=VALUE` settings the training benchmarks pass to every run."""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).parent / "results"


def run_settings(parser: argparse.ArgumentParser, items: list[str]) -> dict[str, Any]:
    """`--set KEY=VALUE` items as settings, each value read as YAML; a malformed item is
    the parser's error."""
    import yaml

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            parser.error(f"--set {item}: expected KEY=VALUE")
        out[key] = yaml.safe_load(value)
    return out


def machine() -> dict[str, Any]:
    import mujoco
    import numpy

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return {
        "cpu": platform.processor() or platform.machine(),
        "cores": cores,
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": numpy.__version__,
        "command": _command(),
    }


def _command() -> str:
    """The command line as run from the repository root, whichever checkout ran it, quoted
    so that a shell runs it as it was."""
    script = Path(sys.argv[0])
    if script.is_absolute():
        script = Path("benchmarks") / script.name  # every benchmark lives in benchmarks/
    return shlex.join([Path(sys.executable).name, script.as_posix(), *sys.argv[1:]])


REPO = Path(__file__).resolve().parents[1]


def _relative(value: Any) -> Any:
    """Paths inside the repository written relative to it, so results hold no machine's
    folders."""
    if isinstance(value, str) and value.startswith(f"{REPO}/"):
        return value[len(str(REPO)) + 1 :]
    if isinstance(value, dict):
        return {k: _relative(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_relative(v) for v in value]
    return value


def write(name: str, result: dict[str, Any], folder: Path = RESULTS) -> Path:
    """`result` with the machine's facts as `folder`/`name` (JSON), replaced whole."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(_relative({"machine": machine(), **result}), indent=2))
    tmp.replace(path)
    return path
