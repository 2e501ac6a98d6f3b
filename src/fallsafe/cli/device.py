"""`fallsafe evaluate device`: the stability region with and without the exoskeleton."""

from __future__ import annotations

from pathlib import Path

import typer

from fallsafe.cores import MAX_WORKERS
from fallsafe.errors import FallsafeError


def evaluate_device_command(
    policy: str = typer.Option(
        None, help="recovery policy: its folder (fallsafe train recovery) or a shipped name"
    ),
    design: Path = typer.Option(None, help="a device design YAML: trains its policy first"),
    samples: int = typer.Option(10_000, help="with --design: fall predictor samples"),
    steps: int = typer.Option(300_000, help="with --design: recovery policy PPO steps"),
    predictor: str = typer.Option(
        None, help="fall predictor: its folder or a shipped name [the policy's own]"
    ),
    out: Path = typer.Option(Path("runs/device-eval"), help="folder for device.json and plot"),
    swing: float = typer.Option(0.3, help="push at this fraction of the left swing"),
    directions: int = typer.Option(8, help="push directions round the circle"),
    trials: int = typer.Option(3, help="trials per magnitude, with initial noise"),
    max_force: float = typer.Option(2000.0, help="the search's ceiling, N"),
    workers: int = typer.Option(None, help="processes [every core]"),
    switch: str = typer.Option(
        "predictor",
        help="what turns the device on: 'predictor' (the thesis's) or 'push' (each push's "
        "onset: what the policy adds when on in time)",
    ),
) -> None:
    """Measure what the hip exoskeleton buys (thesis 4.4): the stability region (50 ms
    pelvis pushes) of the human alone, of the human wearing the device switched off (its
    mass without its torques) and of the human wearing the device, whose recovery policy
    its fall predictor switches on. Writes device.json (the three regions in region.json's
    shape and the areas' ratios) and device_region.png under --out.

    Your own device: --design my_device.yaml (sensors, actuation, torque_limit,
    sensor_delay, mass) trains its predictor and recovery policy under <out>/designs/
    first, or reuses them.

    Example: fallsafe evaluate device --policy runs/rec/both-2d --out runs/dev
    """
    import math

    from fallsafe.learn.artifacts import check_out_folder
    from fallsafe.methods.assist.evaluate import evaluate_device

    if not (math.isfinite(swing) and 0.0 <= swing <= 1.0):
        raise FallsafeError(f"--swing {swing}: expected a fraction within [0, 1]")
    if not 1 <= directions <= 360 or not 1 <= trials <= 1000:
        raise FallsafeError(
            f"--directions {directions} and --trials {trials}: expected 1-360 and 1-1000"
        )
    if not (math.isfinite(max_force) and 0.0 < max_force <= 1e5):
        raise FallsafeError(f"--max-force {max_force}: expected within (0, 100000] N")
    if switch not in ("predictor", "push"):
        raise FallsafeError(f"--switch {switch}: expected 'predictor' or 'push'")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise FallsafeError(f"--workers {workers}: expected 1-{MAX_WORKERS}")
    if (policy is None) == (design is None):
        raise FallsafeError("give --policy (a recovery policy folder) or --design (a YAML file)")
    if not 100 <= samples <= 2_000_000 or not 1 <= steps <= 10**9:
        raise FallsafeError(
            f"--samples {samples} and --steps {steps}: expected 100-2000000 and >= 1"
        )
    from fallsafe.policies import folder_of

    policy = folder_of(policy) if policy is not None else None
    predictor = folder_of(predictor) if predictor is not None else None
    for name, path in (("--policy", policy), ("--predictor", predictor)):
        if path is not None and not path.is_dir():
            raise FallsafeError(f"{name} {path}: no such folder or shipped policy")
    check_out_folder(out)
    if design is not None:
        from fallsafe.methods.assist.design import load_design, trained_design

        if not design.is_file():
            raise FallsafeError(f"--design {design}: no such file")
        policy, predictor = trained_design(load_design(design), out / "designs", samples, steps)
    report = evaluate_device(
        policy, out, predictor, swing, directions, trials, max_force, workers, switch=switch
    )

    def change(ratio: float | None) -> str:
        return "-" if ratio is None else f"{ratio - 1:+.0%}"

    print(
        f"region area: human alone {report['human_alone']['region']['area_N2']:.0f} N^2, "
        f"worn switched off {report['worn_idle']['region']['area_N2']:.0f} N^2, "
        f"with the device {report['with_device']['region']['area_N2']:.0f} N^2 "
        f"({change(report['area_ratio'])} over the human alone, "
        f"{change(report['area_ratio_over_worn_idle'])} over the device switched off); "
        f"wrote {out / 'device.json'}"
    )
