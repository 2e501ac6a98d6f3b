"""Wall time of the demo's stability region (COMAN-like humanoid, PD, 8 directions, 0.2 s
torso pushes, 10 trials a point) with 1 and 2 worker processes and through a private
local Ray cluster, side by side; and of one direction alone, where only the trial-level
jobs can use a second worker. The regions must agree.

Writes benchmarks/results/stability_region.json: the speed-ups (targets: 2 workers
>= 1.8x, Ray >= 1.6x, one direction >= 1.6x), the time per trial and Ray's per-task
overhead with the scaling they imply beyond one machine, and the region beside the
thesis's postural-balance push range (1-51 N, section 3.2).

    python benchmarks/stability_region.py --repeats 2 [--no-ray]
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import time

from _common import write

from fallsafe.cli.region import DEMO_REGION as DEMO
from fallsafe.evaluate import RegionConfig, evaluate_region
from fallsafe.evaluate.executor import run_jobs

ONE_DIRECTION = {**DEMO, "directions_deg": [0.0]}


def _noop(job: int) -> int:
    return job


def _ray_overhead(tasks: int = 400) -> dict[str, float]:
    """Seconds to start the private cluster, and per task of a no-op, round trip."""
    start = time.perf_counter()
    list(run_jobs(_noop, [0], ray_address="local"))
    started = time.perf_counter() - start
    start = time.perf_counter()
    list(run_jobs(_noop, list(range(tasks)), ray_address="local"))
    return {"startup_s": started, "per_task_s": (time.perf_counter() - start) / tasks}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--no-ray", action="store_true", help="leave the Ray runs out")
    args = parser.parse_args()
    use_ray = not args.no_ray and importlib.util.find_spec("ray") is not None
    overhead = _ray_overhead() if use_ray else None
    runs = {
        "1 worker": (DEMO, {"workers": 1}),
        "2 workers": (DEMO, {"workers": 2}),
        "one direction, 1 worker": (ONE_DIRECTION, {"workers": 1}),
        "one direction, 2 workers": (ONE_DIRECTION, {"workers": 2}),
    }
    if use_ray:
        runs["ray local"] = (DEMO, {"ray": "local"})
    times: dict[str, list[float]] = {name: [] for name in runs}
    regions = {}
    for _ in range(args.repeats):
        for name, (settings, how) in runs.items():  # interleaved: noise hits all alike
            start = time.perf_counter()
            regions[name] = evaluate_region(RegionConfig(**settings, **how))
            times[name].append(time.perf_counter() - start)
    for name, region in regions.items():
        same = regions["one direction, 1 worker" if "one" in name else "1 worker"]
        assert region.max_force_N == same.max_force_N, f"{name}: the region differs"
    best = {name: min(t) for name, t in times.items()}
    region = regions["1 worker"]
    trials = DEMO["trials"] * sum(len(e) for e in region.evaluated)
    per_trial = best["1 worker"] / trials
    rounds = max(len(e) for e in region.evaluated)
    out = {
        "budget": {**DEMO, "repeats": args.repeats, "magnitude_N": [0, 200], "stay_up_s": 2.0},
        "wall_time_s": times,
        "speedup_2_workers": best["1 worker"] / best["2 workers"],
        "speedup_one_direction_2_workers": best["one direction, 1 worker"]
        / best["one direction, 2 workers"],
        "targets": {"2_workers": 1.8, "ray_local": 1.6, "one_direction_2_workers": 1.6},
        "trials": trials,
        "rounds": rounds,
        "per_trial_s": per_trial,
    }
    if use_ray:
        out["speedup_ray_local"] = best["1 worker"] / best["ray local"]
        out["ray"] = overhead
        # Each round's jobs are the directions still searching times the trials (80 in
        # the first round here): with W workers a round takes ceil(jobs / W) trials plus
        # the per-task overhead, so the speed-up grows with W until W reaches the jobs.
        jobs = [DEMO["trials"] * sum(len(e) > r for e in region.evaluated) for r in range(rounds)]
        expected = {}
        for workers in (2, 8, 32, 80):
            wall = sum(math.ceil(j / workers) * (per_trial + overhead["per_task_s"]) for j in jobs)
            expected[str(workers)] = best["1 worker"] / wall
        out["expected_speedup_by_workers"] = expected
        out["scaling_note"] = (
            f"per trial {per_trial * 1e3:.0f} ms against Ray's {overhead['per_task_s'] * 1e3:.1f}"
            f" ms per task: the overhead is {overhead['per_task_s'] / per_trial:.1%} of a trial."
            f" A round has at most {max(jobs)} trials (directions x trials), so workers beyond"
            " that number sit idle; more directions or trials per point widen each round."
            " The expected speed-ups are upper bounds: trials differ in length (a fall ends"
            " one early) and a round waits for its slowest, and a cluster of several"
            " machines adds its network's round trip to the per-task overhead"
        )
    out["region"] = {
        "directions_deg": region.directions_deg,
        "max_force_N": region.max_force_N,
        "max_impulse_Ns": region.max_impulse_Ns,
        "area_N2": region.area_N2,
    }
    out["thesis"] = {
        "postural_push_range_N": [1, 51],
        "note": "thesis 3.2 trains postural balance on 1-51 N torso pushes of 0.2 s",
    }
    path = write("stability_region.json", out)
    line = ", ".join(f"{name} {t:.1f} s" for name, t in best.items())
    print(f"{line}; speed-up 2 workers {out['speedup_2_workers']:.2f} -> {path}")


if __name__ == "__main__":
    main()
