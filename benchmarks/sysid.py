"""System identification (thesis chapter 5): CMA-ES fits the quadruped to a stand-in robot.

The stand-in (`fallsafe.methods.sysid.standin`) has hidden parameter values and another
contact model (elliptic cones, a different constraint impedance) and noisy sensors. It
records trajectories under the thesis's two protocols; `fallsafe.methods.sysid.fit`
identifies the eight parameters from one set, and the error is measured on a second,
held-out set recorded under other commands. Writes benchmarks/results/sysid.json and
sysid_convergence.png: each parameter's true, fitted and relative error, the held-out
error of the nominal, the fitted and the true values (in the fitted model), and the
error's reduction (thesis target: >= 10x, parameters within 10%).

    python benchmarks/sysid.py                    # 12 + 12 trajectories of 4 s, 60 generations
    python benchmarks/sysid.py --suspended 30 --ground 30 --seconds 10   # the thesis's 60
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _common import RESULTS, write

from fallsafe.methods.sysid.fit import (
    DEFAULT_PARAMS,
    FitConfig,
    fit,
    heldout_errors,
    heldout_trajectory_errors,
    relative_error,
    state_scale,
)
from fallsafe.methods.sysid.simulate import RobotModel
from fallsafe.methods.sysid.standin import StandInRobot
from fallsafe.report.sysid_plot import plot_convergence


def torso_mass_scan(data, truth: dict, scale, threads: int) -> dict:
    """J on the ground trajectories against the torso's mass, every other parameter at the
    stand-in's value, in the fitted model and in one with the stand-in's friction cones:
    where each has its minimum shows what the contact model's difference does to the
    identified mass."""
    ground = data.subset([i for i, p in enumerate(data.protocol) if p == "ground"])
    masses = np.round(np.linspace(3.0, 7.0, 9), 2).tolist()
    out = {"torso_mass_kg": masses, "true": truth["torso_mass"]}
    for name, elliptic in (("fitted_model", False), ("stand_in_cones", True)):
        robot = RobotModel.quadruped(elliptic_cones=elliptic)
        values = [{**truth, "torso_mass": m} for m in masses]
        out[name] = heldout_errors(robot, ground, values, scale, threads)
        out[f"{name}_best_kg"] = masses[int(np.argmin(out[name]))]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot-seed", type=int, default=0, help="the stand-in's hidden draw")
    parser.add_argument("--suspended", type=int, default=6, help="fit trajectories, suspended")
    parser.add_argument("--ground", type=int, default=6, help="fit trajectories, on the ground")
    parser.add_argument("--heldout", type=int, default=6, help="held-out ones of each protocol")
    parser.add_argument("--seconds", type=float, default=4.0)
    parser.add_argument("--rate", type=float, default=30.0)
    parser.add_argument("--generations", type=int, default=60)
    parser.add_argument("--population", type=int, default=12)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0, help="seed of the search")
    args = parser.parse_args()

    start = time.perf_counter()
    robot_truth = StandInRobot(args.robot_seed)
    data = robot_truth.record_protocols(
        args.suspended, args.ground, args.seconds, args.rate, seed=1, threads=args.threads
    )
    heldout = robot_truth.record_protocols(
        args.heldout, args.heldout, args.seconds, args.rate, seed=2, threads=args.threads
    )
    record_s = time.perf_counter() - start
    robot = RobotModel.quadruped()
    config = FitConfig(
        params=list(DEFAULT_PARAMS),
        generations=args.generations,
        population=args.population,
        seed=args.seed,
        threads=args.threads,
    )
    result = fit(robot, data, config)
    truth = robot_truth.reveal()
    fitted = {n: p["fitted"] for n, p in result["parameters"].items()}
    scale = state_scale(data)
    protocols = {
        "all": list(range(len(heldout.protocol))),
        "suspended": [i for i, p in enumerate(heldout.protocol) if p == "suspended"],
        "ground": [i for i, p in enumerate(heldout.protocol) if p == "ground"],
    }
    held = {}
    for name, index in protocols.items():
        subset = heldout.subset(index)
        nominal, best, true = heldout_errors(
            robot, subset, [{}, fitted, truth], scale, args.threads
        )
        held[name] = {
            "nominal": nominal,
            "fitted": best,
            "true_values": true,
            "reduction": nominal / best,
        }
    each = heldout_trajectory_errors(robot, heldout, [{}, fitted, truth], scale, args.threads)
    held["per_trajectory"] = {
        "protocol": list(heldout.protocol),
        "nominal": each[0].tolist(),
        "fitted": each[1].tolist(),
        "true_values": each[2].tolist(),
        "median_reduction": {
            p: float(np.median(each[0][idx] / each[1][idx])) for p, idx in protocols.items() if idx
        },
    }
    parameters = {
        name: {
            "true": truth[name],
            "fitted": p["fitted"],
            "nominal": p["nominal"],
            "spread": p["spread"],
            "relative_error": relative_error(p["fitted"], truth[name]),
            "unit": p["unit"],
        }
        for name, p in result["parameters"].items()
    }
    # Servo damping and joint damping both act as -c qdot: only their sum shows while
    # the servos stay below their torque limit.
    both = {
        "true": truth["kd"] + truth["damping"],
        "fitted": fitted["kd"] + fitted["damping"],
    }
    both["relative_error"] = relative_error(both["fitted"], both["true"])
    within = [n for n, p in parameters.items() if p["relative_error"] <= 0.10]
    scan = torso_mass_scan(data, truth, scale, args.threads)
    report = {
        "budget": {
            "fit_trajectories": {"suspended": args.suspended, "ground": args.ground},
            "heldout_trajectories": {"suspended": args.heldout, "ground": args.heldout},
            "seconds": args.seconds,
            "rate_hz": args.rate,
            "generations": args.generations,
            "population": args.population,
            "evaluations": result["evaluations"],
        },
        "stand_in": {"seed": args.robot_seed, "contact_model": "elliptic cones, other solimp"},
        "parameters": parameters,
        "kd_plus_damping": both,
        "within_10_percent": within,
        "fit_error": result["error"],
        "heldout_error": held,
        "heldout_error_reduction": held["all"]["reduction"],
        "torso_mass_scan": scan,
        "thesis_targets": {"relative_error": 0.10, "heldout_error_reduction": 10.0},
        "wall_time_s": {
            "recording": record_s,
            "fit": result["wall_time_s"],
            "total": time.perf_counter() - start,
        },
        "history": result["history"],
    }
    path = write("sysid.json", report)
    plot_convergence(
        result["history"], RESULTS / "sysid_convergence.png", result["error"]["nominal"]
    )
    print(f"wrote {path}")
    for name, p in parameters.items():
        print(
            f"  {name:18s} true {p['true']:9.4g} fitted {p['fitted']:9.4g} "
            f"({100 * p['relative_error']:.0f}%)"
        )
    print(
        f"  kd + damping: true {both['true']:.3g}, fitted {both['fitted']:.3g} "
        f"({100 * both['relative_error']:.0f}%)"
    )
    for name, h in held.items():
        if name == "per_trajectory":
            continue
        print(
            f"  held-out {name}: nominal {h['nominal']:.4g}, fitted {h['fitted']:.4g} "
            f"({h['reduction']:.1f}x), true values {h['true_values']:.4g}"
        )
    print(
        f"  median held-out reduction per trajectory: {held['per_trajectory']['median_reduction']}"
    )
    print(
        f"  {len(within)} of {len(parameters)} parameters within 10%; "
        f"{report['wall_time_s']['total']:.0f} s"
    )


if __name__ == "__main__":
    main()
