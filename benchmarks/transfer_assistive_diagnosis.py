"""Where the error-aware policy's stability region goes on the exoskeleton across people.

Reads the runs of an assistive comparison (`benchmarks/transfer.py --task assistive ...`,
its sweep folder given by --sweep) and measures each region with that benchmark's protocol
(50 ms pelvis pushes, 8 directions, the policy's own device, parameters clipped to their
training ranges):

- every EAP seed on the 5 testing people with its error input held at zero: a copy of the
  run whose error function returns the code of no error whatever it is given, so that the
  policy acts on (s, mu, 0) as in its pre-training;
- the first seed's EAP, DR and UP, and the idle device, on the run's own people: its
  validation people (drawn from the training ranges, never trained on) and its first
  three training people.

    python benchmarks/transfer_assistive_diagnosis.py \\
        --sweep runs/transfer-bench/assistive-300k-set-0d50540e

Writes transfer_assistive_diagnosis.json; each region is kept under the sweep folder
(`regions-diagnosis/`), so a killed call resumes. About 40 regions, a minute each on two
workers.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np
import torch
from _common import RESULTS, write
from transfer import METHODS, REGION, person_region, testing_environments

from fallsafe.methods.transfer.config import TransferConfig
from fallsafe.methods.transfer.error import ErrorFunction

#: How many of the run's training people the own-people study measures (its validation
#: people are all measured).
TRAINING_PEOPLE = 3


def with_error_held_at_zero(folder: Path, out: Path) -> Path:
    """A copy of EAP run `folder` at `out` whose error function always gives e = 0."""
    if not (out / "error_function.pt").exists():
        shutil.copytree(folder, out, ignore=shutil.ignore_patterns("checkpoint", "tensorboard"))
        error_fn = ErrorFunction.load(out / "error_function.pt")
        last = error_fn.encoder[-1]  # the layer that writes the code e is measured from
        with torch.no_grad():
            last.weight.zero_()
            last.bias.copy_(error_fn.zero_code)
        error_fn.save(out / "error_function.pt")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", type=Path, required=True, help="the comparison's folder")
    parser.add_argument("--seeds", type=int, default=4, help="EAP seeds with e held at 0")
    parser.add_argument("--region-trials", type=int, default=3)
    parser.add_argument("--results", type=Path, default=RESULTS)
    args = parser.parse_args()
    if args.seeds < 1 or args.region_trials < 1:
        parser.error(f"--seeds {args.seeds}, --region-trials {args.region_trials}: expected >= 1")
    runs = {m: [args.sweep / f"method-{m}_seed-{s}" for s in range(args.seeds)] for m in METHODS}
    missing = [str(f) for fs in runs.values() for f in fs if not (f / "manifest.json").exists()]
    if missing:
        parser.error(f"--sweep {args.sweep}: no finished run in {', '.join(missing)}")
    start = time.perf_counter()
    manifests = {m: [json.loads((f / "manifest.json").read_text()) for f in fs]
                 for m, fs in runs.items()}  # fmt: skip
    people = testing_environments(TransferConfig(**manifests["eap"][0]["config"]))
    cache = args.sweep / "regions-diagnosis"

    held = []  # [seed][testing person]
    for folder, manifest in zip(runs["eap"], manifests["eap"], strict=True):
        copy = with_error_held_at_zero(folder, args.sweep / "error-held-at-zero" / folder.name)
        held.append([
            person_region(str(copy), manifest, p, args.region_trials,
                          cache / f"{folder.name}-error-zero-person{k}.json")
            for k, p in enumerate(people)
        ])  # fmt: skip
        print(f"{folder.name} with e = 0: {np.mean(held[-1]):.0f} N^2", flush=True)

    own = {}
    environments = manifests["eap"][0]["environments"]  # every method's seed 0 draws the same
    groups = {"validation": environments["validation"],
              "training": environments["train"][:TRAINING_PEOPLE]}  # fmt: skip
    controllers = {"idle": ("zero", None)}
    controllers.update({m: (str(runs[m][0]), manifests[m][0]) for m in METHODS})
    for name, (controller, manifest) in controllers.items():
        own[name] = {}
        for group, group_people in groups.items():
            tag = "idle" if controller == "zero" else Path(controller).name
            own[name][group] = [
                person_region(controller, manifest, p, args.region_trials,
                              cache / f"{tag}-{group}{k}.json")
                for k, p in enumerate(group_people)
            ]  # fmt: skip
        print(f"{name} on its own people: {own[name]}", flush=True)

    result = {
        "sweep": args.sweep.name,
        "protocol": {**REGION, "trials": args.region_trials},
        "eap_error_held_at_zero": {
            "area_N2_per_seed_and_person": held,
            "mean_area_N2_per_seed": np.mean(held, axis=1).tolist(),
            "mean_area_N2": float(np.mean(held)),
        },
        "own_people_seed_0": {
            "people": groups,
            "area_N2": own,
            "mean_area_N2": {
                n: {g: float(np.mean(a)) for g, a in gs.items()} for n, gs in own.items()
            },
        },
        "this_call_s": time.perf_counter() - start,
    }
    print(f"diagnosis -> {write('transfer_assistive_diagnosis.json', result, args.results)}")


if __name__ == "__main__":
    main()
