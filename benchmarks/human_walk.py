"""The human walking policy: throughput of its training beside the physics, and the
shipped policy's validation against the issue's targets.

Side by side in one run (steps per second on this machine; one env step = 10 physics
steps of 2 ms, the policy at 50 Hz):
(a) physics alone: `mujoco.rollout` of the human model with servo targets, no Python;
(b) fallsafe/HumanWalk-v0 stepped in fallsafe's BatchedVecEnv (16 copies, one process);
(c) PPO training samples per second (`fallsafe.methods.assist.WalkingTraining`, the
    shipped config's batch shape, a short run), rollouts and updates together;
(d) the physics of the human wearing the hip exoskeleton (connect constraints), for scale.
Then, if a policy is given (default: the shipped walking/human, if present), its
manifest's samples and wall time and `fallsafe evaluate gait`'s figures against the
targets: 20 s walked by the default and 10 sampled bodies, hip and knee correlation with
the reference >= 0.9 (cycles from heel strike to heel strike, and by the policy's gait
clock), speed and step length within 15% of the reference's, foot-placement error < 4 cm,
and a human-alone region that falls inside 0-800 N in 5 of 8 directions with no
direction at the search's ceiling.

    python benchmarks/human_walk.py [--policy PATH] [--repeats 3] [--train-steps 16384]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np
import torch
from mujoco import rollout

from fallsafe.bodies import exo, human
from fallsafe.cores import default_workers
from fallsafe.learn.vec_env import BatchedVecEnv
from fallsafe.methods.assist import WalkingConfig, WalkingTraining
from fallsafe.tasks.human_walk import HumanWalk

# The shipped policy's folder (it may not exist yet: training takes hours).
SHIPPED = Path(__file__).parents[1] / "src/fallsafe/policies/walking/human"


def physics_alone(model: mujoco.MjModel, n: int, steps: int, threads: int, seed: int) -> float:
    """Env steps per second (10 physics steps each) of `model` under random servo targets."""
    data = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    rng = np.random.default_rng(seed)
    ctrl = np.zeros((n, steps * 10, model.nu))
    servos = [model.actuator(f"{j}_servo").id for j in human.JOINTS]
    targets = 0.2 * rng.uniform(-1, 1, (n, steps, len(servos)))
    ctrl[:, :, servos] = np.repeat(targets, 10, axis=1)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    with rollout.Rollout(nthread=threads if threads > 1 else 0) as r:
        start = time.perf_counter()
        r.rollout(model, datas, np.repeat(state[None], n, axis=0), ctrl)
        return n * steps / (time.perf_counter() - start)


def env_steps(n: int, steps: int, threads: int, seed: int) -> float:
    vec = BatchedVecEnv(
        [lambda: HumanWalk(push_max=0.0) for _ in range(n)], threads=threads, seed=seed
    )
    rng = np.random.default_rng(seed)
    vec.reset()
    start = time.perf_counter()
    for _ in range(steps):
        vec.step(rng.uniform(-0.3, 0.3, (n, 23)))
    elapsed = time.perf_counter() - start
    vec.close()
    return n * steps / elapsed


def training_samples(total: int, threads: int, seed: int) -> float:
    torch.set_num_threads(1)
    config = WalkingConfig(total_steps=total, threads=threads, seed=seed, body_sampling_from=None)
    with tempfile.TemporaryDirectory() as out:
        run = WalkingTraining(config, Path(out) / "run", log=lambda _: None, tensorboard=False)
        start = time.perf_counter()
        manifest = run.run()
        return manifest["steps"] / (time.perf_counter() - start)


def targets(report: dict) -> dict:
    out = {"walks_20s_every_body": report["survival"]["all_walked_full"]}
    if "curve_metrics" in report:
        for joint, m in report["curve_metrics"].items():
            out[f"{joint}_correlation_ge_0.9"] = m["vs_reference"]["correlation"] >= 0.9
        for joint, m in report["by_gait_clock"]["metrics"].items():
            out[f"{joint}_correlation_by_gait_clock_ge_0.9"] = m["correlation"] >= 0.9
        errors = [
            p["error_cm"] for p in report["foot_placement"]["pushes"] if p["error_cm"] is not None
        ]
        out["foot_placement_error_lt_4cm"] = bool(errors) and max(errors) < 4.0
    if "spatiotemporal" in report:
        own, ref = report["spatiotemporal"], report["reference_spatiotemporal"]
        for key in ("speed_mps", "step_length_m"):
            out[f"{key}_within_15pct_of_reference"] = bool(abs(own[key] / ref[key] - 1) <= 0.15)
    if "region" in report:
        r = report["region"]
        inside = sum(f < 800.0 for f in r["max_force_N"])
        out["region_falls_inside_800N_in_5_of_8_directions"] = inside >= 5
        out["region_no_direction_at_ceiling"] = not any(r["saturated_at_max"])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=SHIPPED)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=100, help="env steps per copy, (a)(b)(d)")
    parser.add_argument("--train-steps", type=int, default=16384, help="samples of (c)")
    parser.add_argument("--no-validation", action="store_true")
    args = parser.parse_args()
    threads = default_workers()
    body, worn = human.build(), exo.build()
    rows: dict[str, list[float]] = {
        k: [] for k in ("a_physics", "b_env", "c_training", "d_exo_physics")
    }
    for r in range(args.repeats):  # interleaved, so machine noise hits each alike
        rows["a_physics"].append(physics_alone(body, args.envs, args.steps, threads, r))
        rows["b_env"].append(env_steps(args.envs, args.steps, threads, r))
        rows["c_training"].append(training_samples(args.train_steps, threads, r))
        rows["d_exo_physics"].append(physics_alone(worn, args.envs, args.steps, threads, r))
    a, b, c, d = (np.array(rows[k]) for k in rows)
    result = {
        "budget": {
            "envs": args.envs,
            "steps": args.steps,
            "train_steps": args.train_steps,
            "repeats": args.repeats,
            "threads": threads,
        },
        "steps_per_s": rows,
        "median_steps_per_s": {k: float(np.median(v)) for k, v in rows.items()},
        "ratio_env_over_physics": float(np.median(b / a)),
        "ratio_training_over_physics": float(np.median(c / a)),
        "ratio_exo_over_human_physics": float(np.median(d / a)),
    }
    if args.policy.exists() and not args.no_validation:
        from fallsafe.evaluate.gait import evaluate_gait

        manifest_path = args.policy / "manifest.json"
        if manifest_path.is_file():
            manifest = json.loads(manifest_path.read_text())
            result["shipped"] = {k: manifest.get(k) for k in ("steps", "wall_time_s", "config")}
        report = evaluate_gait(str(args.policy))
        result["validation"] = report
        result["targets_met"] = targets(report)
    from _common import write

    path = write("human_walk.json", result)
    med = result["median_steps_per_s"]
    print(
        f"steps/s: physics {med['a_physics']:.0f}, env {med['b_env']:.0f} "
        f"({result['ratio_env_over_physics']:.2f} of physics), training "
        f"{med['c_training']:.0f} ({result['ratio_training_over_physics']:.2f}), with exo "
        f"physics {med['d_exo_physics']:.0f}"
    )
    if "targets_met" in result:
        print("targets:", result["targets_met"])
    print("->", path)


if __name__ == "__main__":
    main()
