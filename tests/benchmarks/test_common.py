"""benchmarks/_common.py: what every result records about how it was made."""

from __future__ import annotations

import shlex
import sys


def test_the_recorded_command_runs_again_from_the_repository_root_as_it_was(
    import_benchmark, monkeypatch
):
    common = import_benchmark("_common")
    argv = ["/tmp/copy/benchmarks/transfer.py", "--set", "task_options={push_min: 400.0}"]
    monkeypatch.setattr(sys, "argv", argv)
    words = shlex.split(common._command())
    assert words[1:] == ["benchmarks/transfer.py", "--set", "task_options={push_min: 400.0}"]
