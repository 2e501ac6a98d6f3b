"""The `fallsafe` command."""

from __future__ import annotations

import sys

import typer
from typer.exceptions import TyperException

from fallsafe.cli.evaluate import evaluate_app
from fallsafe.cli.region import demo_app
from fallsafe.cli.train import train_app
from fallsafe.errors import FallsafeError

app = typer.Typer(
    help="Learn and evaluate control policies that keep bipedal agents from falling.\n\n"
    "Example: fallsafe demo",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.add_typer(demo_app, name="demo")
app.add_typer(evaluate_app, name="evaluate")

app.add_typer(train_app, name="train")


def main(argv: list[str] | None = None) -> None:
    """Entry point: user mistakes end with one line on stderr and exit code 2."""
    try:
        app(args=argv, standalone_mode=False)
    except FallsafeError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    except (typer.Abort, KeyboardInterrupt):
        print("aborted", file=sys.stderr)
        sys.exit(130)
    except typer.Exit as err:
        sys.exit(err.exit_code)
    except TyperException as err:
        if type(err).__name__ == "NoArgsIsHelpError":
            return  # a bare `fallsafe` or group: typer has printed its help
        message = err.format_message() if hasattr(err, "format_message") else str(err)
        print(f"error: {message}", file=sys.stderr)
        sys.exit(2)
