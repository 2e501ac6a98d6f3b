"""`fallsafe evaluate region` and `fallsafe demo`: measure and write a stability region."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer
import yaml
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn
from rich.table import Table

from fallsafe.errors import FallsafeError
from fallsafe.evaluate.config import load_region_config
from fallsafe.learn.artifacts import check_out_folder

# The demo's region: the thesis's region-of-attraction setting (0.2 s torso pushes).
DEMO_REGION: dict[str, Any] = {
    "task": "fallsafe/ComanStand-v0",
    "controller": "pd",
    "directions": 8,
    "duration": 0.2,
    "trials": 10,
    "tolerance": 0.5,
}


def _range(text: str, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise FallsafeError(f"{name} '{text}': expected LOW:HIGH, e.g. 0:200") from None
    return lo, hi


def _task_args(items: list[str], flag: str = "--task-arg") -> dict[str, Any]:
    """KEY=VALUE items as a mapping, each value read as YAML (a number, a word, a list)."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise FallsafeError(f"{flag} '{item}': expected KEY=VALUE, e.g. seed=3")
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            raise FallsafeError(
                f"{flag} '{item}': the value is not YAML (a number, a word, [a, b] ...)"
            ) from None
    return out


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as err:
        raise FallsafeError(f"config file '{path}': {err.strerror}") from None
    except UnicodeDecodeError:
        raise FallsafeError(f"config file '{path}' is not text; expected YAML") from None
    except yaml.YAMLError as err:
        raise FallsafeError(
            f"config file '{path}' is not valid YAML: {err}".splitlines()[0]
        ) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise FallsafeError(f"config file '{path}': expected a mapping of keys to values")
    return data


def run_region(settings: dict[str, Any], out: Path, console: Console, video: bool = False) -> None:
    from fallsafe.evaluate.region import evaluate_region
    from fallsafe.report.region_plot import write_region

    config = load_region_config(settings)
    check_out_folder(out)
    angles = config.direction_angles_deg()
    agent = config.model or config.task
    console.print(
        f"[bold]stability region[/] of {agent} under '{config.controller}': "
        f"{len(angles)} directions, {config.duration:g} s pushes, "
        f"{config.trials} trials per point at {config.success_rate:.0%} success"
    )
    columns = [
        *Progress.get_default_columns()[:1],
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    ]
    with Progress(*columns, console=console, transient=True) as bar:
        task = bar.add_task("points", total=None)
        result = evaluate_region(
            config, lambda done, total: bar.update(task, completed=done, total=total)
        )
    table = Table(title=f"largest push survived (area {result.area_N2:.0f} N^2)")
    for col in ("direction (deg)", "force (N)", "impulse (N s)", "delta v (m/s)"):
        table.add_column(col, justify="right")
    for a, f, i in zip(
        result.directions_deg, result.max_force_N, result.max_impulse_Ns, strict=True
    ):
        sat = "+" if f >= config.magnitude_max else ""
        table.add_row(f"{a:g}", f"{f:.1f}{sat}", f"{i:.2f}", f"{i / result.total_mass_kg:.3f}")
    console.print(table)
    if result.monotonicity_violations_deg:
        console.print(
            f"grid contradicts bisection's monotonicity at {result.monotonicity_violations_deg} deg"
        )
    json_path, png_path = write_region(result, out)
    console.print(f"wrote {json_path} and {png_path} in {result.wall_time_s:.1f} s")
    if video:
        from fallsafe.report.region_video import record_boundary

        with Progress(*columns, console=console, transient=True) as bar:
            task = bar.add_task("boundary videos", total=None)
            videos = record_boundary(
                result, out, lambda done, total: bar.update(task, completed=done, total=total)
            )
        console.print(f"wrote {len(videos)} boundary videos under {out / 'videos'}")


def region(
    config: Path = typer.Option(None, "--config", help="YAML file of settings (keys as below)"),
    task: str = typer.Option(None, help="registered task id [fallsafe/ComanStand-v0]"),
    model: str = typer.Option(None, help="a MuJoCo model file to evaluate instead of a task"),
    push_body: str = typer.Option(None, help="body to push (with --model)"),
    fall: str = typer.Option(None, help="fall criterion: tilt:45, height:pelvis:0.6, contact:head"),
    controller: str = typer.Option(None, help="pd, zero, random, or a policy file [pd]"),
    directions: int = typer.Option(None, help="push directions over the circle or sector [8]"),
    sector: str = typer.Option(None, help="limit directions to FROM:TO degrees"),
    directions_deg: str = typer.Option(None, help="explicit directions, e.g. 0,90,180"),
    magnitude: str = typer.Option(None, help="magnitude range LOW:HIGH in N [0:200]"),
    duration: float = typer.Option(None, help="push duration, s [0.2]"),
    onset: float = typer.Option(None, help="push start after reset, s [0.5]"),
    stay_up: float = typer.Option(None, help="s the agent must stay up after the push [2]"),
    trials: int = typer.Option(None, help="trials per point, with initial noise [5]"),
    success_rate: float = typer.Option(None, help="success rate that counts [0.9]"),
    tolerance: float = typer.Option(None, help="bisection tolerance, N [1]"),
    mode: str = typer.Option(None, help="bisect, grid or both [bisect]"),
    grid_points: int = typer.Option(None, help="magnitudes per direction in grid mode [11]"),
    seed: int = typer.Option(None, help="seed of the initial-state noise [0]"),
    workers: int = typer.Option(None, help="local processes [every core]"),
    ray: str = typer.Option(
        None, "--ray", help="Ray: 'local' (a private cluster), 'auto' (the one here), HOST:PORT"
    ),
    task_arg: list[str] = typer.Option(
        None, "--task-arg", help="task option KEY=VALUE, repeatable, e.g. actuation=torque"
    ),
    out: Path = typer.Option(Path("runs/region"), help="folder for region.json and region.png"),
    video: bool = typer.Option(
        False,
        "--video",
        help="also record, per direction, the largest push survived and the smallest that "
        "fell (videos/*.mp4, videos.json)",
    ),
) -> None:
    """Measure an agent's stability region: the largest push survived per direction.

    Example: fallsafe evaluate region --task fallsafe/ComanStand-v0 --controller pd
    --directions 8 --duration 0.2 --out runs/coman
    """
    settings = _read_yaml(config) if config else {}
    overrides = {
        "task": task,
        "model": model,
        "push_body": push_body,
        "fall": fall,
        "controller": controller,
        "directions": directions,
        "duration": duration,
        "onset": onset,
        "stay_up": stay_up,
        "trials": trials,
        "success_rate": success_rate,
        "tolerance": tolerance,
        "mode": mode,
        "grid_points": grid_points,
        "seed": seed,
        "workers": workers,
        "ray": ray,
    }
    if sector is not None:
        overrides["sector_deg"] = _range(sector, "--sector")
    if directions_deg is not None:
        try:
            overrides["directions_deg"] = [float(a) for a in directions_deg.split(",") if a.strip()]
        except ValueError:
            raise FallsafeError(
                f"--directions-deg '{directions_deg}': expected e.g. 0,90,180"
            ) from None
    if magnitude is not None:
        overrides["magnitude_min"], overrides["magnitude_max"] = _range(magnitude, "--magnitude")
    if task_arg:
        given = settings.get("task_kwargs") or {}
        if not isinstance(given, dict):
            raise FallsafeError(f"task_kwargs = {given!r}: expected a mapping of option: value")
        settings["task_kwargs"] = {**given, **_task_args(task_arg)}
    settings.update({k: v for k, v in overrides.items() if v is not None})
    if model is not None and task is None:
        settings["task"] = None  # a model file replaces the default task
    run_region(settings, out, Console(stderr=False), video=video)


demo_app = typer.Typer(
    help="The README's main job: the COMAN-like humanoid's stability region under its PD "
    "controller (8 directions, 0.2 s torso pushes); `demo balance` compares PD, LQR and the "
    "shipped residual policy.\n\nExample: fallsafe demo",
    invoke_without_command=True,
)


@demo_app.callback()
def demo(
    ctx: typer.Context,
    out: Path = typer.Option(Path("runs/demo"), help="folder for region.json and region.png"),
    workers: int = typer.Option(None, help="local processes [every core]"),
) -> None:
    """The COMAN-like humanoid standing under its PD controller: its stability region for 8
    directions of 0.2 s torso pushes, as a table, region.json and region.png.

    Example: fallsafe demo --out runs/demo
    """
    if ctx.invoked_subcommand is not None:
        return
    settings: dict[str, Any] = dict(DEMO_REGION)
    if workers is not None:
        settings["workers"] = workers
    run_region(settings, out, Console())


@demo_app.command("balance")
def demo_balance(
    problem: str = typer.Option("postural", help="postural or stepping [postural]"),
    out: Path = typer.Option(None, help="folder for the results [runs/demo-balance-PROBLEM]"),
    trials: int = typer.Option(3, help="trials per point"),
    workers: int = typer.Option(None, help="local processes [every core]"),
) -> None:
    """PD, LQR, and LQR with the shipped residual policy on the standing humanoid: their
    stability regions under one protocol, overlaid in regions.png, in regions.json. The
    stepping problem adds the LQR with the stepping controller, and pushes within 45 deg
    of forward (5 directions).

    Example: fallsafe demo balance --problem stepping --trials 3
    """
    import json

    from fallsafe.evaluate.region import evaluate_region
    from fallsafe.files import write_json
    from fallsafe.policies import shipped
    from fallsafe.report.region_plot import plot_overlay

    if problem not in ("postural", "stepping"):
        raise FallsafeError(f"--problem '{problem}': expected 'postural' or 'stepping'")
    out = out or Path(f"runs/demo-balance-{problem}")
    check_out_folder(out)
    policy = shipped(f"balance/{problem}-adaptive")
    manifest = json.loads((policy / "manifest.json").read_text())
    protocol: dict[str, Any] = {
        "directions": 8,
        "duration": 0.2,
        "trials": trials,
        "tolerance": 1.0,
        "magnitude_max": 150.0,
        "workers": workers,
    }
    agents: dict[str, dict[str, Any]] = {
        "PD": {"task": "fallsafe/ComanStand-v0", "controller": "pd"},
        "LQR": {"task": "fallsafe/ComanBalance-v0", "controller": "zero"},
    }
    if problem == "stepping":
        # The sector of the pushes the policy trained on, as its training measured it.
        from fallsafe.methods.balance.config import BalanceConfig
        from fallsafe.methods.balance.train import evaluation_protocol

        trained = evaluation_protocol("zero", BalanceConfig(**manifest["config"]), trials)
        protocol |= {"directions": trained.directions, "sector_deg": trained.sector_deg}
        agents["LQR + stepping"] = {
            "task": "fallsafe/ComanBalance-v0",
            "task_kwargs": {"model_based": "stepping"},
            "controller": "zero",
        }
    agents["LQR + stepping + residual" if problem == "stepping" else "LQR + residual"] = {
        "task": manifest["task"],
        "task_kwargs": manifest["task_kwargs"],
        "controller": str(policy),
    }
    console = Console()
    regions = {}
    for name, agent in agents.items():
        console.print(f"measuring {name} ...")
        result = evaluate_region(load_region_config({**protocol, **agent}))
        regions[name] = {
            k: v
            for k, v in result.to_json().items()
            if k in ("directions_deg", "max_force_N", "max_impulse_Ns", "area_N2")
        }
    table = Table(title="largest 0.2 s torso push survived (N)")
    table.add_column("direction (deg)", justify="right")
    for name in regions:
        table.add_column(name, justify="right")
    for i, angle in enumerate(regions["PD"]["directions_deg"]):
        table.add_row(f"{angle:g}", *(f"{r['max_force_N'][i]:.0f}" for r in regions.values()))
    table.add_row("area (N^2)", *(f"{r['area_N2']:.0f}" for r in regions.values()))
    console.print(table)
    write_json(
        out / "regions.json",
        {
            "regions": regions,
            "protocol": protocol,
            "policy": str(policy),
            "policy_steps": manifest["steps"],
        },
    )
    plot_overlay(
        regions, out / "regions.png", f"COMAN-like humanoid ({problem}): " + ", ".join(regions)
    )
    console.print(f"wrote {out / 'regions.json'} and {out / 'regions.png'}")
