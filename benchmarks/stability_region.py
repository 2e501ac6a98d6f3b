"""Wall time of the demo's stability region (COMAN-like humanoid, PD, 8 directions, 0.2 s
torso pushes) with 1 and with 2 worker processes, side by side; the regions must agree.

Writes benchmarks/results/stability_region.json with the speed-up (target >= 1.7) and the
region itself beside the thesis's postural-balance push range (1-51 N, section 3.2).

    python benchmarks/stability_region.py --repeats 2
"""

from __future__ import annotations

import argparse
import time

from _common import write

from fallsafe.cli.region import DEMO_REGION as DEMO
from fallsafe.evaluate import RegionConfig, evaluate_region


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    times: dict[int, list[float]] = {1: [], 2: []}
    regions = {}
    for _ in range(args.repeats):
        for workers in (1, 2):  # interleaved so machine noise hits both alike
            start = time.perf_counter()
            result = evaluate_region(RegionConfig(**DEMO, workers=workers))
            times[workers].append(time.perf_counter() - start)
            regions[workers] = result
    assert regions[1].max_force_N == regions[2].max_force_N, "regions differ across workers"
    best = {w: min(t) for w, t in times.items()}
    region = regions[1]
    out = {
        "budget": {**DEMO, "repeats": args.repeats, "magnitude_N": [0, 200], "stay_up_s": 2.0},
        "wall_time_s": {str(w): t for w, t in times.items()},
        "speedup_2_workers": best[1] / best[2],
        "target_speedup": 1.7,
        "region": {
            "directions_deg": region.directions_deg,
            "max_force_N": region.max_force_N,
            "max_impulse_Ns": region.max_impulse_Ns,
            "area_N2": region.area_N2,
        },
        "thesis": {
            "postural_push_range_N": [1, 51],
            "note": "thesis 3.2 trains postural balance on 1-51 N torso pushes of 0.2 s",
        },
    }
    path = write("stability_region.json", out)
    print(
        f"speed-up {out['speedup_2_workers']:.2f} (1 worker {best[1]:.1f} s, "
        f"2 workers {best[2]:.1f} s) -> {path}"
    )


if __name__ == "__main__":
    main()
