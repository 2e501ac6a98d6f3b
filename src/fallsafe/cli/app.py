"""The `fallsafe` command's typer app and the handling of how a command ends."""

from __future__ import annotations

import sys

import typer
from typer.exceptions import TyperException

from fallsafe.cli.evaluate import evaluate_app
from fallsafe.cli.policies import policies_app
from fallsafe.cli.record import record_command
from fallsafe.cli.region import demo_app
from fallsafe.cli.report import report_command
from fallsafe.cli.sweep import sweep_command
from fallsafe.cli.sysid import fit_command, trajectories_command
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
app.add_typer(policies_app, name="policies")
app.command("record")(record_command)
app.command("report")(report_command)
app.command("trajectories")(trajectories_command)
app.command("fit")(fit_command)
app.command("sweep")(sweep_command)

app.add_typer(train_app, name="train")


@app.command("people")
def people(
    seed: int = typer.Option(0, help="seed of the draw"),
    train: int = typer.Option(10, help="people from the training ranges"),
    test: int = typer.Option(5, help="people from the testing ranges"),
    out: str = typer.Option("runs/people.json", help="JSON file to write"),
) -> None:
    """Draw the thesis's agents: people whose body figures and hidden dynamics come from
    the human's training or testing ranges (`fallsafe.bodies.human`), as JSON; give an
    agent's "params" to fallsafe/HumanWalk-v0 (`params=...`) to simulate that person.

    Example: fallsafe people --seed 0 --out runs/people.json
    """
    from pathlib import Path

    from fallsafe.bodies.human import thesis_agents
    from fallsafe.files import write_json
    from fallsafe.learn.artifacts import check_out_folder

    if not (0 <= train <= 10_000 and 0 <= test <= 10_000):
        raise FallsafeError(f"--train {train} and --test {test}: expected counts 0-10000")
    if not 0 <= seed < 2**32:
        raise FallsafeError(f"--seed {seed}: expected within [0, 2^32)")
    if Path(out).is_dir():
        raise FallsafeError(f"--out '{out}' is a folder: expected a JSON file to write")
    check_out_folder(Path(out).parent)
    agents = thesis_agents(seed, train, test)
    write_json(Path(out), agents)
    for a in agents:
        p = a["params"]
        print(
            f"{a['name']}: {p['mass']:.1f} kg, {p['height']:.2f} m, leg {p['leg_length']:.2f}"
            f" m, foot {p['foot_length']:.3f} m, damping {p['joint_damping']:.2f}, torque "
            f"{p['torque_limit']:.0f} N m, kp {p['pd_kp']:.0f}, "
            f"delay {1000 * p['sensor_delay']:.0f} ms"
        )
    print(f"wrote {out}")


def run(argv: list[str] | None) -> None:
    """Run the command line `argv` (sys.argv when None); see `fallsafe.cli.main`."""
    from pydantic import ValidationError

    from fallsafe.evaluate.config import validation_message

    try:
        code = app(args=argv, standalone_mode=False)
    except FallsafeError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    except ValidationError as err:  # a setting checked where the library builds its config
        print(f"error: {validation_message(err)}", file=sys.stderr)
        sys.exit(2)
    except (typer.Abort, KeyboardInterrupt):
        code = 130
    except typer.Exit as err:
        sys.exit(err.exit_code)
    except TyperException as err:
        if type(err).__name__ == "NoArgsIsHelpError":
            return  # a bare `fallsafe` or group: typer has printed its help
        message = err.format_message() if hasattr(err, "format_message") else str(err)
        print(f"error: {message}", file=sys.stderr)
        sys.exit(2)
    if code == 130:  # typer hands Ctrl-C back as this return value
        from fallsafe.learn.artifacts import held_run_folders

        words = " ".join(sys.argv[1:] if argv is None else argv)
        where = "; ".join(
            f"its last checkpoint is in {folder / 'checkpoint'} (continue with --resume)"
            if (folder / "checkpoint").exists() or (folder / "checkpoint.json").exists()
            else f"{folder} holds no checkpoint yet"
            for folder in held_run_folders()
        )
        print(f"interrupted: fallsafe {words}" + (f"; {where}" if where else ""), file=sys.stderr)
        sys.exit(130)
    if isinstance(code, int) and code != 0:
        sys.exit(code)
