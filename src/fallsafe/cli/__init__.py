"""The `fallsafe` command.

This module imports nothing heavy, so that a Ctrl-C while the command is still loading
ends it like a Ctrl-C later: one line and exit code 130, no traceback.
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> None:
    """Entry point: user mistakes end with one line on stderr and exit code 2; Ctrl-C
    with one line and exit code 130. Run folders are let go of however it ends."""
    try:
        from fallsafe.cli.app import run
        from fallsafe.learn.artifacts import release_run_folders
    except KeyboardInterrupt:
        words = " ".join(sys.argv[1:] if argv is None else argv)
        print(f"interrupted: fallsafe {words} (while loading)", file=sys.stderr)
        sys.exit(130)
    try:
        run(argv)
    finally:
        release_run_folders()
