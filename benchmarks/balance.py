"""Humanoid push recovery (thesis 3.2), postural or stepping problem, beside the thesis.

Postural (--problem postural, the default):
1. The LQR weight table: for each Q (R = diag(0.005, 0.005)), our gain K and the largest
   backward and forward 0.2 s torso push the LQR alone survives (thesis: -11/11, -16/26,
   -21/46, -16/41 N); K for Q = diag(1000, 1000, 10, 10) beside the thesis's.
2. The regions of the model-based controllers alone on the methods' protocol: the
   standing COM PD controller (`fallsafe demo`'s, on ComanStand-v0) and the LQR.
3. The three methods (naive, uniform, adaptive), each trained by `fallsafe train balance`
   with PPO at --steps (default 500000 per policy; the thesis: TRPO, 50000 x 1200 = 60M)
   for --seeds seeds, through `fallsafe sweep` (resumable; --jobs trainings at a time):
   learning curves, final regions on one protocol with their mean and spread over seeds,
   the regions overlaid; and adaptive with TRPO at the same samples (seed 0), to say
   which algorithm measures better.

Writes benchmarks/results/balance.json, balance_regions.png and balance_curves.png.

Stepping (--problem stepping: pushes 60-140 N within 45 deg of forward, beyond the LQR
alone's limits): the regions of the model-based controllers alone (the LQR; the LQR with
the whole-body stepping controller) and of the three methods over seeds on the stepping
protocol (5 directions from -45 to 45 deg), the pushes each policy recovers by stepping,
curves and the regions overlaid. Writes balance_stepping.json, balance_stepping_regions.png
and balance_stepping_curves.png. --push-scale S trains on pushes S times the default (same
evaluation protocol) and writes balance_stepping-xS.json and its plots.

Sensitivity (--sensitivity): adaptive sampling on the postural problem, seed 0, with k_l,
k_u, the polygon's initial size and the update interval K each moved from its default
alone (the thesis's study); writes balance_sensitivity.json.

The plots show each method's first seed; the JSON's `methods.<name>` hold every seed's
region (`regions_by_seed`), the area's mean, spread and values (`area_N2_mean`,
`area_N2_std`, `area_N2_per_seed`) and the largest push per direction averaged over seeds.

    python benchmarks/balance.py --steps 500000 --seeds 3 --runs runs/balance-bench
    python benchmarks/balance.py --problem stepping --steps 1000000 --seeds 3
    python benchmarks/balance.py --sensitivity --steps 300000
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from _common import RESULTS, run_settings, write

from fallsafe.evaluate import RegionConfig, evaluate_region
from fallsafe.methods.balance.config import BalanceConfig
from fallsafe.methods.balance.train import evaluation_protocol
from fallsafe.report.region_plot import plot_overlay
from fallsafe.sweep import SweepConfig, run_sweep
from fallsafe.tasks.coman_balance import ComanBalance

THESIS_Q_TABLE = {  # Q diagonal -> (largest backward, largest forward push), N
    (100, 100, 1, 1): (-11, 11),
    (200, 200, 2, 2): (-16, 26),
    (1000, 1000, 10, 10): (-21, 46),
    (2000, 2000, 20, 20): (-16, 41),
}
THESIS_K = [[-448, -1.30, -45.2, -0.14], [-1.30, 447, -0.13, 47.3]]
METHODS = ("naive", "uniform", "adaptive")


def lqr_table(trials: int) -> list[dict]:
    rows = []
    for q, thesis in THESIS_Q_TABLE.items():
        env = ComanBalance(Q=q)
        region = evaluate_region(
            RegionConfig(
                task="fallsafe/ComanBalance-v0",
                task_kwargs={"Q": list(q)},
                controller="zero",
                directions_deg=[180.0, 0.0],
                trials=trials,
                tolerance=1.0,
                magnitude_max=150.0,
            )
        )
        rows.append(
            {
                "Q": list(q),
                "R": [0.005, 0.005],
                "K": np.round(env.lqr.K, 2).tolist(),
                "backward_N": -region.max_force_N[0],
                "forward_N": region.max_force_N[1],
                "thesis_backward_N": thesis[0],
                "thesis_forward_N": thesis[1],
            }
        )
        print(
            f"Q {q}: backward {-region.max_force_N[0]:.0f} N, forward "
            f"{region.max_force_N[1]:.0f} N (thesis {thesis[0]}/{thesis[1]})",
            flush=True,
        )
    return rows


def train_methods(
    args: argparse.Namespace,
    problem: str,
    settings: dict | None = None,
    tag: str = "",
    extra_runs: list[dict] | None = None,
) -> dict[str, list[Path]]:
    """Every method for every seed (and `extra_runs`) trained through `fallsafe sweep`
    under --runs, resumable; the run folders by label ('adaptive', 'adaptive trpo')."""
    sweep = SweepConfig(
        method="balance",
        settings={
            "problem": problem,
            "total_steps": args.steps,
            **(settings or {}),
            **args.overrides,
        },
        grid={"method": list(METHODS), "seed": list(range(args.seeds))},
        runs=extra_runs or [],
        metrics=["region.area_N2"],
    )
    # the budget is in the folder's name: a run at another budget is another run
    table = run_sweep(sweep, args.runs / f"{problem}{tag}-{args.steps // 1000}k", args.jobs)
    folders: dict[str, list[Path]] = {}
    for row in table["runs"]:
        if row["status"].startswith("failed"):
            raise SystemExit(f"run {row['run']} {row['status']} (see {row['folder']}/train.log)")
        own = row["settings"]
        algorithm = own.get("algorithm", "ppo")
        label = own["method"] + ("" if algorithm == "ppo" else f" {algorithm}")
        folders.setdefault(label, []).append(Path(row["folder"]))
    return folders


#: the standing humanoid under the COM PD controller of `fallsafe demo` (ComanStand-v0)
PD_ALONE = {"task": "fallsafe/ComanStand-v0", "task_kwargs": {}, "controller": "pd"}


def controllers_alone(protocol: RegionConfig, names: dict[str, str | dict]) -> dict[str, dict]:
    """The region of each controller alone on the methods' protocol: `names` maps a label
    to a model_based controller of ComanBalance-v0 (the residual at zero) or to changes of
    the protocol (another task and controller)."""
    out = {}
    for label, name in names.items():
        if isinstance(name, str):
            update = {"task_kwargs": protocol.task_kwargs | {"model_based": name}}
        else:
            update = name
        region = evaluate_region(protocol.model_copy(update=update))
        out[label] = {"region": region.to_json() | {"config": None}}
        print(f"{label}: {[round(f) for f in region.max_force_N]} N", flush=True)
    return out


def plot(results: dict, path_regions: Path, path_curves: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot_overlay(
        {name: r["region"] for name, r in results.items()},
        path_regions,
        title,
    )
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, r in results.items():
        if "curve" not in r:
            continue  # a controller without training
        curve = r["curve"]
        rows = [c for c in curve if "mean_thesis_return" in c]
        axes[0].plot(
            [c["steps"] for c in rows], [c["mean_thesis_return"] for c in rows], label=name
        )
        regions = [c for c in curve if "region_area_N2" in c]
        axes[1].plot(
            [c["steps"] for c in regions], [c["region_area_N2"] for c in regions], "o-", label=name
        )
    axes[0].set_ylabel("episode return (thesis reward)")
    axes[1].set_ylabel("region area on the fixed protocol (N²)")
    for ax in axes:
        ax.set_xlabel("training steps")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path_curves, dpi=110)
    plt.close(fig)


def budget(args: argparse.Namespace, start: float) -> dict:
    return {
        "steps_per_policy": args.steps,
        "algorithm": "PPO",
        "seeds": args.seeds,
        "settings": args.overrides,
        "this_call_s": time.perf_counter() - start,  # runs already trained are reused
        "thesis_budget": "TRPO, 50000 samples x 1200 iterations = 60M per policy",
    }


def method_results(folders: dict[str, list[Path]]) -> dict[str, dict]:
    """Per label, over its seeds' runs: the first seed's region, metrics and curve (the
    plots), every seed's region, and the area's and each direction's mean and spread."""
    results = {}
    for label, runs in folders.items():
        manifests = [json.loads((f / "manifest.json").read_text()) for f in runs]
        regions = [m["metrics"]["region"] for m in manifests]
        areas = [r["area_N2"] for r in regions]
        forces = np.array([r["max_force_N"] for r in regions])
        results[label] = {
            "folder": str(runs[0]),
            "region": regions[0],
            "regions_by_seed": regions,
            "area_N2_mean": float(np.mean(areas)),
            "area_N2_std": float(np.std(areas)),
            "area_N2_per_seed": areas,
            "max_force_N_mean": forces.mean(axis=0).tolist(),
            "max_force_N_std": forces.std(axis=0).tolist(),
            "metrics": {k: v for k, v in manifests[0]["metrics"].items() if k != "region"},
            "mean_thesis_return_last_5_per_seed": [
                m["metrics"]["mean_thesis_return_last_5"] for m in manifests
            ],
            "wall_time_s": [m["wall_time_s"] for m in manifests],
            "steps": manifests[0]["steps"],
            "curve": json.loads((runs[0] / "curve.json").read_text()),
        }
    return results


def comparison(results: dict[str, dict], model_based: str) -> dict:
    """The issue's targets over seeds: the methods in order of mean area (target: adaptive,
    uniform, naive) and adaptive's mean area over the model-based controller alone's
    (target: 2x)."""
    order = sorted(METHODS, key=lambda m: results[m]["area_N2_mean"], reverse=True)
    alone = results[model_based]["region"]["area_N2"]
    return {
        "order_by_mean_area": order,
        "order_as_thesis": order == ["adaptive", "uniform", "naive"],
        "adaptive_over_model_based": results["adaptive"]["area_N2_mean"] / alone if alone else None,
        "model_based": model_based,
    }


#: the pushes on which recoveries by stepping are counted, N
STEP_COUNT_MAGNITUDES = (60.0, 80.0, 100.0, 120.0, 140.0)


def recoveries_by_stepping(controller: str, protocol: RegionConfig) -> dict:
    """Over the protocol's directions and STEP_COUNT_MAGNITUDES (one trial each, seed
    1000): how many pushes `controller` ('zero' or a run folder) survives, and how many of
    those it survives by stepping (its stepper took at least one step)."""
    from fallsafe.bodies import coman
    from fallsafe.learn.policy import load_policy
    from fallsafe.sim import Push

    if controller == "zero":
        kwargs, act = protocol.task_kwargs, lambda obs: np.zeros(12)
    else:
        manifest = json.loads((Path(controller) / "manifest.json").read_text())
        kwargs, act = manifest["task_kwargs"], load_policy(controller).act
    env = ComanBalance(**kwargs)
    low, high = protocol.sector_deg
    directions = np.linspace(low, high, protocol.directions)
    pushes = survived = by_stepping = 0
    for direction in directions:
        for magnitude in STEP_COUNT_MAGNITUDES:
            push = Push(coman.TORSO, np.radians(direction), magnitude, protocol.duration,
                        protocol.onset)  # fmt: skip
            obs, _ = env.reset(seed=protocol.seed, options={"pushes": [push]})
            while True:
                obs, _, terminated, truncated, _ = env.step(act(obs))
                if terminated or truncated:
                    break
            pushes += 1
            if not terminated:
                survived += 1
                by_stepping += bool(env.stepper is not None and env.stepper.steps)
    return {
        "magnitudes_N": list(STEP_COUNT_MAGNITUDES),
        "directions_deg": directions.tolist(),
        "pushes": pushes,
        "survived": survived,
        "survived_by_stepping": by_stepping,
    }


def stepping(args: argparse.Namespace) -> None:
    start = time.perf_counter()
    settings, tag = {}, ""
    if args.push_scale != 1.0:
        # The issue's pushes times the scale; the runs' manifests keep them.
        tag = f"-x{args.push_scale:g}"
        defaults = BalanceConfig(problem="stepping")
        p = defaults.pushes
        settings = {
            "pushes": p.model_dump()
            | {
                "magnitude_low": p.magnitude_low * args.push_scale,
                "magnitude_high": p.magnitude_high * args.push_scale,
            },
            "adaptive": {"initial": defaults.adaptive.initial * args.push_scale},
        }
    protocol = evaluation_protocol(
        "zero", BalanceConfig(problem="stepping"), BalanceConfig().final_trials
    )
    folders = train_methods(args, "stepping", settings, tag)
    alone = controllers_alone(protocol, {"lqr alone": "lqr", "stepping alone": "stepping"})
    results = alone | method_results(folders)
    # Does the residual lean on the stepper? The same policies (first seed) with the steps
    # switched off.
    without_steps = {}
    for method in ("uniform", "adaptive"):
        folder = folders[method][0]
        manifest = json.loads((folder / "manifest.json").read_text())
        kwargs = manifest["task_kwargs"] | {"model_based": "lqr"}
        region = evaluate_region(
            protocol.model_copy(update={"task_kwargs": kwargs, "controller": str(folder)})
        )
        without_steps[f"{method}, steps off"] = region.to_json() | {"config": None}
        print(f"{method} with steps off: {[round(f) for f in region.max_force_N]} N", flush=True)
    # The policies' own steps: of the pushes each survives, how many by stepping.
    steps = {"stepping alone": recoveries_by_stepping("zero", protocol)}
    for method in ("uniform", "adaptive"):
        for seed, folder in enumerate(folders[method]):
            steps[f"{method} seed {seed}"] = recoveries_by_stepping(str(folder), protocol)
    for label, count in steps.items():
        print(f"{label}: survives {count['survived']} of {count['pushes']}, "
              f"{count['survived_by_stepping']} by stepping", flush=True)  # fmt: skip
    plot(
        results,
        RESULTS / f"balance_stepping{tag}_regions.png",
        RESULTS / f"balance_stepping{tag}_curves.png",
        f"COMAN-like humanoid, stepping problem{tag}, 0.2 s torso pushes",
    )
    means = {m: np.asarray(results[m]["max_force_N_mean"]) for m in METHODS}
    best_other = np.maximum(means["naive"], means["uniform"])
    adaptive = means["adaptive"]
    out = {
        "budget": budget(args, start),
        "push_scale": args.push_scale,
        "training_pushes": BalanceConfig(problem="stepping", **settings).pushes.model_dump(),
        "protocol": protocol.model_dump(exclude={"controller"}),
        "comparison": comparison(results, "stepping alone"),
        "methods": results,
        "residual_with_steps_off": without_steps,
        "recoveries_by_stepping": steps,
        "adaptive_gain_over_best_other_per_direction": dict(
            zip(
                [f"{d:g}" for d in results["adaptive"]["region"]["directions_deg"]],
                (adaptive / best_other - 1.0).tolist(),
                strict=True,
            )
        ),
        "thesis_reward_ours_last_5_iterations": {
            m: results[m]["mean_thesis_return_last_5_per_seed"] for m in METHODS
        },
    }
    path = write(f"balance_stepping{tag}.json", out)
    print(json.dumps(out["adaptive_gain_over_best_other_per_direction"], indent=1), "->", path)


#: the thesis's sensitivity study of adaptive sampling: each parameter moved from the
#: default (k_l 0.8, k_u 1.1, initial 5 N, K 4) with the others held
SENSITIVITY = {
    "k_low": (0.6, 0.9),
    "k_high": (1.05, 1.2),
    "initial": (2.0, 15.0),
    "update_every": (1, 8),
}


def sensitivity(args: argparse.Namespace) -> None:
    """Adaptive sampling on the postural problem, seed 0, the default and each parameter
    of SENSITIVITY moved alone; writes balance_sensitivity.json."""
    start = time.perf_counter()
    runs = [{"method": "adaptive", "seed": 0}] + [
        {"method": "adaptive", "seed": 0, "adaptive": {name: value}}
        for name, values in SENSITIVITY.items()
        for value in values
    ]
    sweep = SweepConfig(
        method="balance",
        settings={"problem": "postural", "total_steps": args.steps, **args.overrides},
        runs=runs,
        metrics=["region.area_N2"],
    )
    table = run_sweep(sweep, args.runs / f"sensitivity-{args.steps // 1000}k", args.jobs)
    default = BalanceConfig().adaptive.model_dump()
    rows = []
    for row in table["runs"]:
        if row["status"].startswith("failed"):
            raise SystemExit(f"run {row['run']} {row['status']} (see {row['folder']}/train.log)")
        changed = row["settings"].get("adaptive", {})
        manifest = json.loads((Path(row["folder"]) / "manifest.json").read_text())
        region = manifest["metrics"]["region"]
        name, value = next(iter(changed.items())) if changed else ("default", None)
        rows.append(
            {
                "parameter": name,
                "value": value,
                "adaptive": default | changed,
                "area_N2": region["area_N2"],
                "max_force_N": region["max_force_N"],
                "wall_time_s": manifest["wall_time_s"],
            }
        )
    base = next(r["area_N2"] for r in rows if r["parameter"] == "default")
    for r in rows:
        r["area_over_default"] = r["area_N2"] / base
        print(f"{r['parameter']} {r['value']}: {r['area_N2']:.0f} N^2", flush=True)
    out = {"budget": budget(args, start) | {"seeds": 1}, "runs": rows}
    print("->", write("balance_sensitivity.json", out))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", choices=("postural", "stepping"), default="postural")
    parser.add_argument("--steps", type=int, default=500_000, help="training steps per policy")
    parser.add_argument("--runs", type=Path, default=Path("runs/balance-bench"))
    parser.add_argument("--seeds", type=int, default=3, help="seeds 0..N-1 of every method")
    parser.add_argument("--jobs", type=int, default=2, help="trainings at a time")
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="a setting of every run (docs/balance.md lists them), e.g. final_trials=3",
    )  # fmt: skip
    parser.add_argument("--trials", type=int, default=3, help="trials per point, LQR table")
    parser.add_argument(
        "--push-scale",
        type=float,
        default=1.0,
        help="stepping: the training pushes (60-140 N) and the adaptive polygon's start times this",
    )
    parser.add_argument(
        "--sensitivity",
        action="store_true",
        help="postural: adaptive sampling's k_l, k_u, initial size and K each moved (seed 0)",
    )
    args = parser.parse_args()
    if args.seeds < 1:
        parser.error(f"--seeds {args.seeds}: expected 1 or more")
    args.overrides = run_settings(parser, args.set)
    args.runs.mkdir(parents=True, exist_ok=True)
    if args.sensitivity:
        sensitivity(args)
        return
    if args.problem == "stepping":
        stepping(args)
        return
    start = time.perf_counter()
    table = lqr_table(args.trials)
    # The thesis trains with TRPO; the same samples with TRPO say which measures better.
    trpo = {"method": "adaptive", "seed": 0, "algorithm": "trpo"}
    folders = train_methods(args, "postural", extra_runs=[trpo])
    trpo_folder = folders.pop("adaptive trpo")[0]
    protocol = evaluation_protocol("zero", BalanceConfig(), BalanceConfig().final_trials)
    alone = controllers_alone(protocol, {"pd alone": PD_ALONE, "lqr alone": "lqr"})
    results = alone | method_results(folders)
    trpo_manifest = json.loads((trpo_folder / "manifest.json").read_text())
    trpo_result = {
        "region_area_N2": trpo_manifest["metrics"]["region"]["area_N2"],
        "max_force_N": trpo_manifest["metrics"]["region"]["max_force_N"],
        "mean_thesis_return_last_5": trpo_manifest["metrics"]["mean_thesis_return_last_5"],
        "wall_time_s": trpo_manifest["wall_time_s"],
    }
    plot(
        results,
        RESULTS / "balance_regions.png",
        RESULTS / "balance_curves.png",
        "COMAN-like humanoid, 0.2 s torso pushes",
    )
    q1000 = next(r for r in table if r["Q"] == [1000, 1000, 10, 10])
    directions = results["adaptive"]["region"]["directions_deg"]
    back, left = directions.index(180.0), directions.index(90.0)
    others = [results[m]["max_force_N_mean"] for m in ("naive", "uniform")]
    adaptive = results["adaptive"]["max_force_N_mean"]
    out = {
        "budget": budget(args, start),
        "lqr_table": table,
        "adaptive_trpo_vs_ppo": {  # seed 0 of each
            "trpo": trpo_result,
            "ppo": {
                "region_area_N2": results["adaptive"]["region"]["area_N2"],
                "mean_thesis_return_last_5": results["adaptive"]["metrics"][
                    "mean_thesis_return_last_5"
                ],
            },
        },
        "lqr_gain_Q1000": {"ours": q1000["K"], "thesis": THESIS_K},
        "comparison": comparison(results, "lqr alone"),
        "methods": results,
        "adaptive_gain_over_best_other": {
            "backward": adaptive[back] / max(o[back] for o in others) - 1.0,
            "left": adaptive[left] / max(o[left] for o in others) - 1.0,
            "thesis": {"backward": 0.50, "left": 0.38},
        },
        "thesis_reward": {
            "lqr_based": -39.5,
            "naive": -64.8,
            "ours_last_5_iterations": {
                m: results[m]["mean_thesis_return_last_5_per_seed"] for m in METHODS
            },
        },
    }
    path = write("balance.json", out)
    print(
        json.dumps({k: out[k] for k in ("comparison", "adaptive_gain_over_best_other")}, indent=1),
        "->",
        path,
    )


if __name__ == "__main__":
    main()
