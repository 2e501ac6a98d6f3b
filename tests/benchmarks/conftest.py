"""Fixtures for the benchmark scripts' tests."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture
def import_benchmark(monkeypatch) -> Callable[[str], ModuleType]:
    """Imports a script of benchmarks/ afresh, with benchmarks/ on the path as the scripts
    expect (they import `_common` and each other)."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))

    def load(name: str) -> ModuleType:
        sys.modules.pop(name, None)
        return importlib.import_module(name)

    return load
