"""Zero-shot transfer (thesis chapter 5): EAP against DR and UP on unseen dynamics.

Trains each method for `--seeds` seeds as one `fallsafe.sweep` (two runs at a time, one
per core; each run's folder under --root/TASK-STEPSk/, with a tag of the --set settings
when there are any), then writes
benchmarks/results/transfer_TASK.json and transfer_TASK.png: the
learning curves (EAP's error-function samples counted in its budget) and the zero-shot
normalised return (return / the task's maximum; for the walkers, the best return any run
reached on the testing environments) on the same unseen testing environments, mean and
spread over seeds, beside the thesis's ratios (EAP above DR by 60-116%, above UP by
12-77%). `--ablation horizon` adds EAP with T = 1, 3 and 8 beside the default 5;
`--ablation error` the full error against the projected one; `--ablation reference` EAP
with three reference environments drawn from the training ranges; `--ablation centre`
EAP with its reference at the middle of every training range; `--ablation split` EAP with
three random splits of the parameters into observable and hidden (DR sees none of them
and UP all, so a split changes neither); `--ablation-seeds N` runs the ablations on the
first N seeds only (the three methods keep `--seeds`). Runs resume from
their checkpoints when killed; `--jobs` trainings run at a time. On the assistive task every
run, the ablations' included, also gets each testing person's stability region, beside
the idle device's. `--push-study EPISODES`
(assistive) measures, instead, where the device's region goes: falls and returns of the
idle device, every policy and DR trained on pushes around the boundary, on the training
pushes and on pushes around the boundary; and the idle device's learning curve on DR's own
training episodes beside DR's and UP's.

    python benchmarks/transfer.py --task cartpole --seeds 4
    python benchmarks/transfer.py --task hopper --seeds 4 --ablation-seeds 1 --ablation horizon
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import json
import time
from pathlib import Path

import numpy as np
from _common import RESULTS, run_settings, write

from fallsafe.methods.transfer.config import BUDGET, INIT_LOG_STD, MAX_RETURN, TransferConfig
from fallsafe.methods.transfer.error_study import MIN_STATES
from fallsafe.sweep import SweepConfig, run_sweep

METHODS = ("eap", "dr", "up")
# Each test person's region: 50 ms pelvis pushes at 30% of the left swing, 8 directions.
REGION = {
    "task": "fallsafe/AssistiveTransfer-v0", "directions": 8, "duration": 0.05,
    "onset": 1.0, "onset_phase": 0.3, "stay_up": 3.0, "magnitude_max": 1500.0,
    "tolerance": 25.0, "seed": 0,
}  # fmt: skip


def people_walk(people: list[dict]) -> list[dict]:
    """Whether each person, wearing the idle device, walks 20 s unpushed under the task's
    walking policy (the condition for reporting any device result on them)."""
    from fallsafe.tasks.assistive_transfer import AssistiveTransfer

    rows = []
    for k, person in enumerate(people):
        seconds = AssistiveTransfer.walks_unpushed(person)  # the start training admits by
        rows.append({"person": k, "walked_20s": seconds >= 20.0, "seconds": seconds})
    return rows


def check_people(config: TransferConfig, seeds: int) -> dict:
    """Whether every person of the study walks 20 s unpushed, before any training. Each
    seed's D is drawn as its training draws it, a person the walking policy cannot walk
    drawn again (named here); a testing person who falls stops the benchmark."""
    from fallsafe.methods.transfer.envs import EnvironmentSet
    from fallsafe.tasks.assistive_transfer import AssistiveTransfer

    space = AssistiveTransfer.parameter_space()
    out = {}
    for seed in range(seeds):
        d = EnvironmentSet.draw(
            space, config.n_train_envs, config.n_validation_envs, seed,
            admits=AssistiveTransfer.admits,
        )  # fmt: skip
        out[f"seed {seed} D"] = {"people": len(d.train + d.validation), "redrawn": d.rejected}
        who = "; ".join(f"{p['height']:.2f} m, {p['mass']:.0f} kg" for p in d.rejected)
        again = f"; drawn again for those who fall ({who})" if who else ""
        walkers = len(d.train + d.validation)
        print(f"seed {seed} D: {walkers} people who walk 20 s{again}", flush=True)
    testing = testing_environments(config)  # any seed's
    out["testing"] = people_walk(testing)
    falls = [r for r in out["testing"] if not r["walked_20s"]]
    print(f"testing: {len(testing) - len(falls)} of {len(testing)} walk 20 s", flush=True)
    if falls:
        who = ", ".join(
            f"person {r['person']} ({testing[r['person']]['height']:.2f} m) falls at "
            f"{r['seconds']:.1f} s"
            for r in falls
        )  # fmt: skip
        raise SystemExit(f"the walking policy cannot walk testing {who}: no device result")
    return out


POLICY_FILES = ("policy.zip", "error_function.pt")  # what a transfer policy acts with


def policy_fingerprint(controller: str) -> str | None:
    """sha256 over a policy folder's POLICY_FILES (None for a built-in controller such as
    'zero'): a retrained policy in the same folder has another fingerprint."""
    folder = Path(controller)
    if not folder.is_dir():
        return None
    digest = hashlib.sha256()
    for name in POLICY_FILES:
        if (folder / name).exists():
            digest.update(name.encode() + (folder / name).read_bytes())
    return digest.hexdigest()


def cached_region(config, path: Path) -> dict:
    """The region `config` describes, read from `path` when it holds one measured under the
    same settings with the same policy files, else measured and written there (so a killed
    benchmark resumes, and a retrained policy is measured again)."""
    from fallsafe.evaluate import evaluate_region
    from fallsafe.files import write_json

    settings = json.loads(json.dumps(config.model_dump()))
    fingerprint = policy_fingerprint(config.controller)
    if path.exists():
        saved = json.loads(path.read_text())
        if saved.get("config") == settings and saved.get("policy_sha256") == fingerprint:
            return saved
    result = {**evaluate_region(config).to_json(), "policy_sha256": fingerprint}
    write_json(path, result)
    return result


def cached_zero_shot(folder: str, manifest: dict, cache: Path) -> dict:
    """The run's zero-shot test (`zero_shot_metrics`: its testing and nominal returns; the
    run's `manifest` as read from `folder`) measured by the current code on the task's
    testing environments as the current code draws them (`testing_environments`), kept in
    `cache` under the policy's fingerprint and those environments (a trained policy is
    tested again when the way it is tested changes, without training it again). A policy
    given parameters is also tested with them unclipped (`unclipped`: its test returns
    when told values beyond training as they are)."""
    from fallsafe.files import write_json
    from fallsafe.methods.transfer.policy import TransferPolicy
    from fallsafe.methods.transfer.rollout import evaluate_returns
    from fallsafe.methods.transfer.train import zero_shot_metrics

    config = TransferConfig(**manifest["config"])
    testing = testing_environments(config)
    fingerprint = policy_fingerprint(folder)
    path = cache / f"{Path(folder).name}.json"
    if path.exists():
        saved = json.loads(path.read_text())
        same = saved.get("policy_sha256") == fingerprint and saved.get("testing") == testing
        if same and saved.get("code") == ZERO_SHOT_CODE:
            return saved["metrics"]
    policy, _ = TransferPolicy.load(folder)
    observed = manifest["observed"]
    nominal = gym_space(manifest["task"]).defaults()
    metrics = zero_shot_metrics(config, observed, policy.act, testing, nominal)
    if observed and config.task_options.get("clip_observed", True):
        # the nominal values lie inside every training range: only the testing ones change
        raw = {**config.task_options, "clip_observed": False}
        returns = evaluate_returns(
            config.task_id, observed, policy.act, testing, seed=config.seed, options=raw
        )
        metrics["unclipped"] = {"test_returns": returns}
    saved = {"policy_sha256": fingerprint, "code": ZERO_SHOT_CODE, "testing": testing}
    write_json(path, {**saved, "metrics": metrics})
    return metrics


def testing_environments(config: TransferConfig) -> list[dict[str, float]]:
    """The task's unseen testing environments as the current code draws them (the same
    for every seed and method, as training draws them for its own zero-shot test)."""
    from fallsafe.methods.transfer.envs import EnvironmentSet

    return EnvironmentSet(gym_space(config.task_id), [], [], {}).testing(config.test_envs)


#: Names what the zero-shot test does; change it when that changes so cached tests rerun.
ZERO_SHOT_CODE = "observed parameters clipped to their training ranges, and unclipped"


@functools.cache  # one model build per task: every run's retest asks for it
def gym_space(task_id: str):
    """The ParameterSpace of the transfer task `task_id` (shared: not to be changed)."""
    import gymnasium as gym

    import fallsafe.tasks  # noqa: F401 - registers the ids

    env = gym.make(task_id).unwrapped
    space = env.parameter_space()
    env.close()
    return space


def policy_device(manifest: dict) -> dict:
    """The task options a policy was trained with (its device: torque limit and the like),
    less the training pushes, which the region sets itself."""
    options = manifest["config"].get("task_options") or {}
    return {key: value for key, value in options.items() if key not in ("push_min", "push_max")}


def person_region(
    controller: str, manifest: dict | None, person: dict, trials: int, cache: Path
) -> float:
    """The stability region of `person` under the policy in run folder `controller`, whose
    `manifest` gives its inputs and device, or under a built-in controller (manifest None;
    "zero": the idle device). Kept at `cache`."""
    from fallsafe.evaluate import RegionConfig

    observed = manifest["observed"] if manifest else []
    device = policy_device(manifest) if manifest else {}
    # named even at its default: it is part of the region's cache key
    clip = {"clip_observed": device.get("clip_observed", True)} if observed else {}
    config = RegionConfig(
        **REGION, controller=controller, trials=trials,
        task_kwargs={**device, "observed": observed, **clip, "params": person},
    )  # fmt: skip
    return cached_region(config, cache)["area_N2"]


def people_regions(
    folders: dict[str, list[str]], people: list[dict], trials: int, cache: Path
) -> dict:
    """Each test person's stability region with the idle device (zero torques) and with
    each method's (or ablation's) policies, per seed; the mean areas. Each region is kept
    under `cache`."""
    idle = [
        person_region("zero", None, p, trials, cache / f"idle-person{k}.json")
        for k, p in enumerate(people)
    ]
    out = {"idle": {"area_N2_per_person": idle, "mean_area_N2": float(np.mean(idle))}}
    print(f"idle device: mean region {out['idle']['mean_area_N2']:.0f} N^2", flush=True)
    for method, runs in folders.items():
        areas = []  # [seed][person]
        for folder in runs:
            manifest = json.loads((Path(folder) / "manifest.json").read_text())
            name = Path(folder).name
            areas.append([
                person_region(folder, manifest, p, trials, cache / f"{name}-person{k}.json")
                for k, p in enumerate(people)
            ])  # fmt: skip
        per_person = np.mean(areas, axis=0)
        out[method] = {
            "area_N2_per_seed_and_person": areas,
            "mean_area_N2_per_person": per_person.tolist(),
            "mean_area_N2": float(np.mean(areas)),
            "std_over_seeds_N2": float(np.std(np.mean(areas, axis=1))),
            "over_idle": float(np.mean(areas) / np.mean(idle)) if np.mean(idle) else None,
        }
        print(f"{method}: mean region {out[method]['mean_area_N2']:.0f} N^2", flush=True)
    out["protocol"] = {**REGION, "trials": trials}
    return out


def sweep_runs(task: str, seeds: int, ablations: list[str], ablation_seeds: int) -> list[tuple]:
    """(label, the run's own settings) of each training: the three methods on every seed,
    then each ablation's EAP runs on the first `ablation_seeds` seeds."""
    runs = [("", {"method": m, "seed": s}) for m in METHODS for s in range(seeds)]
    extra: list[tuple[str, dict]] = []
    if "horizon" in ablations:
        extra += [(f"horizon{t}", {"horizon": t}) for t in (1, 3, 8)]
    if "error" in ablations:
        extra += [("errorfull", {"error": "full"})]
    if "reference" in ablations:  # three references drawn from the training ranges
        extra += [(f"reference{k}", {"reference": k}) for k in range(3)]
    if "centre" in ablations:  # the reference at the middle of every training range
        extra += [("referencecentre", {"reference": "centre"})]
    if "split" in ablations:  # three random observable / hidden splits, same sizes
        extra += [(f"split{k}", {"observable": names}) for k, names in enumerate(_splits(task, 3))]
    for label, settings in extra:
        runs += [(label, {"method": "eap", "seed": s, **settings}) for s in range(ablation_seeds)]
    return runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="cartpole", choices=sorted(BUDGET))
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument(
        "--ablation", action="append", default=[],
        choices=["horizon", "error", "reference", "centre", "split"],
        help="EAP runs beside the methods: horizons 1, 3 and 8; the full error; three "
        "references drawn from the training ranges; the reference at their centre; three "
        "random observable / hidden splits",
    )  # fmt: skip
    parser.add_argument("--ablation-seeds", type=int, default=None)
    parser.add_argument("--jobs", type=int, default=2, help="trainings at a time")
    parser.add_argument("--root", type=Path, default=Path("runs/transfer-bench"))
    parser.add_argument(
        "--results", type=Path, default=RESULTS,
        help="where the JSONs and plots go (default benchmarks/results: give another for a "
        "trial run, which would replace the committed results)",
    )  # fmt: skip
    parser.add_argument(
        "--sensitivity", action="store_true", help="sweep each parameter for every seed's policies"
    )
    parser.add_argument(
        "--real", type=Path, default=None,
        help="the A1's tasks (quadruped-in-place, quadruped-walk): a sysid.json; test every "
        "policy and the reference gait alone on its stand-in robot (base, a foam mat, a "
        "3.4 kg load, both), told the identified values, and on the policies' own model "
        "with the identified and with the nominal values",
    )  # fmt: skip
    parser.add_argument(
        "--told-in-range", action="store_true",
        help="with --real: tell the policies the identified values clipped into their "
        "training ranges (transfer_TASK_real_told-in-range.json)",
    )  # fmt: skip
    parser.add_argument(
        "--region-trials", type=int, default=3,
        help="assistive: trials per push of each test person's stability region",
    )  # fmt: skip
    parser.add_argument(
        "--error-study", type=int, default=None, metavar="STATES",
        help="only what each EAP run's error input carries (its test return with e, e = 0 "
        "and e shuffled; how much of the T-step error its E and refitted ones, with and "
        "without the hidden parameters, explain on STATES samples): "
        "transfer_TASK_error_study.json",
    )  # fmt: skip
    parser.add_argument(
        "--push-study", type=int, default=None, metavar="EPISODES",
        help="assistive: only where the policies' region goes (falls and returns of the "
        "idle device, every policy and DR trained on boundary pushes, on the training "
        "pushes and on pushes around the boundary, EPISODES per testing person): "
        "transfer_assistive_push_study.json",
    )  # fmt: skip
    parser.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="a setting of every run (docs/transfer.md lists them), e.g. error_samples=200",
    )  # fmt: skip
    args = parser.parse_args()
    if args.real is not None and args.task not in ("quadruped-in-place", "quadruped-walk"):
        parser.error(f"--real tests the A1's tasks on its stand-in robot, not --task {args.task}")
    if args.error_study is not None and args.error_study < MIN_STATES:
        parser.error(f"--error-study {args.error_study}: expected at least {MIN_STATES} states")
    if args.push_study is not None and (args.task != "assistive" or args.push_study < 1):
        parser.error(
            f"--push-study {args.push_study}: expected --task assistive and at least 1 episode"
        )
    if args.seeds < 1:
        parser.error(f"--seeds {args.seeds}: expected at least 1")
    if args.told_in_range and args.real is None:
        parser.error("--told-in-range changes what --real tells the policies: give --real too")
    steps = args.steps or BUDGET[args.task]
    overrides = run_settings(parser, args.set)
    args.root.mkdir(parents=True, exist_ok=True)
    args.results.mkdir(parents=True, exist_ok=True)
    if args.ablation_seeds is not None and not 1 <= args.ablation_seeds <= args.seeds:
        parser.error(f"--ablation-seeds must be between 1 and --seeds ({args.seeds})")
    seeds = range(args.ablation_seeds or args.seeds)
    labelled = sweep_runs(args.task, args.seeds, args.ablation, len(seeds))
    if args.push_study is not None:
        labelled += [
            (name.removeprefix("dr "), {"method": "dr", "seed": s, **settings})
            for name, settings in PUSH_STUDY_RUNS.items()
            for s in range(min(args.seeds, PUSH_STUDY_SEEDS))
        ]
    sweep = SweepConfig(
        method="transfer",
        settings={
            "task": args.task,
            "total_steps": steps,
            **overrides,
        },  # fmt: skip
        runs=[own for _, own in labelled],
        metrics=["test_mean_return"],
    )
    start = time.perf_counter()
    if args.task == "assistive":
        checked_people = check_people(TransferConfig(**sweep.settings), args.seeds)
    # the budget and the --set settings are in the folder's name: a run under other
    # settings is another run, and never trains over this one's folders
    settings_tag = hashlib.sha256(json.dumps(overrides, sort_keys=True).encode()).hexdigest()
    sweep_root = args.root / (
        f"{args.task}-{steps // 1000}k" + (f"-set-{settings_tag[:8]}" if overrides else "")
    )
    table_of_runs = run_sweep(sweep, sweep_root, args.jobs)
    folders: dict[str, list[str]] = {}  # the methods' own runs
    labelled_folders: dict[str, list[str]] = {}  # ablations' and the push study's runs
    manifests = []
    for (label, own), row in zip(labelled, table_of_runs["runs"], strict=True):
        if row["status"].startswith("failed"):
            raise SystemExit(f"run {row['run']} {row['status']} (see {row['folder']}/train.log)")
        manifest = json.loads((Path(row["folder"]) / "manifest.json").read_text())
        manifest["curve"] = json.loads((Path(row["folder"]) / "curve.json").read_text())
        manifest["metrics"].update(
            cached_zero_shot(row["folder"], manifest, sweep_root / "zero-shot")
        )
        manifests.append(manifest)
        key = own["method"] + (f" {label}" if label else "")
        (labelled_folders if label else folders).setdefault(key, []).append(row["folder"])
    if args.push_study is not None:
        people = testing_environments(TransferConfig(**manifests[0]["config"]))
        controllers = {"idle": ["zero"], **folders}
        controllers.update({name: labelled_folders[name] for name in PUSH_STUDY_RUNS})
        study = push_study(controllers, people, args.push_study, sweep_root / "push-episodes")
        study["training_curves"] = training_curves(folders, min(steps, CURVE_STEPS))
        study["training_curves_steps"] = min(steps, CURVE_STEPS)
        study["critic_explained_variance"] = critic_explained_variance(
            {name: f for name, f in controllers.items() if name != "idle"}
        )
        study["critic_explained_variance_settings"] = {
            "explains": CRITIC_EXPLAINS, "early_iterations": CRITIC_EARLY,
            "late_iterations": CRITIC_LATE,
        }  # fmt: skip
        _plot_training_curves(
            study["training_curves"], args.results / "transfer_assistive_training_curves.png"
        )
        study["budget"] = {"steps_per_run": steps, "seeds": args.seeds}
        study["runs_settings"] = PUSH_STUDY_RUNS
        study["this_call_s"] = time.perf_counter() - start  # with any training it did
        print(f"push study -> {write('transfer_assistive_push_study.json', study, args.results)}")
        return
    if args.error_study is not None:
        study = error_study_table(folders["eap"], args.error_study)
        study["budget"] = {"steps_per_run": steps, "seeds": args.seeds, "states": args.error_study}
        study["this_call_s"] = time.perf_counter() - start  # with any training it did
        path = write(f"transfer_{args.task}_error_study.json", study, args.results)
        print(f"error study -> {path}")
        return
    runs: dict[str, list[dict]] = {}
    for (label, own), m in zip(labelled, manifests, strict=True):
        runs.setdefault(own["method"] + (f" {label}" if label else ""), []).append(m)

    def returns(m: dict) -> list[float]:  # clipped and, where tested, unclipped
        return m["metrics"]["test_returns"] + m["metrics"].get("unclipped", {}).get(
            "test_returns", []
        )

    best = max(max(returns(m)) for ms in runs.values() for m in ms)
    testing = testing_environments(TransferConfig(**manifests[0]["config"]))
    reference = reference_only(args.task, testing) if args.task in REFERENCE_TASKS else None
    if reference is not None:
        best = max(best, *reference["test_returns"])
    maximum = MAX_RETURN[args.task] or best
    table = {}
    for key, ms in runs.items():
        per_seed = [float(np.mean(m["metrics"]["test_returns"])) / maximum for m in ms]
        table[key] = {
            "normalised_return_mean": float(np.mean(per_seed)),
            "normalised_return_std": float(np.std(per_seed)),
            "per_seed": per_seed,
            "nominal_return_mean": float(np.mean([m["metrics"]["nominal_return"] for m in ms])),
            "steps": [m["steps"] for m in ms],
            "wall_time_s": [m["wall_time_s"] for m in ms],
        }
        if all("unclipped" in m["metrics"] for m in ms):
            raw = [float(np.mean(m["metrics"]["unclipped"]["test_returns"])) / maximum for m in ms]
            table[key]["unclipped"] = {
                "normalised_return_mean": float(np.mean(raw)),
                "normalised_return_std": float(np.std(raw)),
                "per_seed": raw,
            }
    eap, dr, up = (table[k]["normalised_return_mean"] for k in ("eap", "dr", "up"))
    result = {
        "task": args.task,
        "budget": {
            "steps_per_run": steps,
            "seeds": args.seeds,
            "ablation_seeds": len(seeds),
            "ppo": "8 envs x 256 steps per iteration, minibatch 256, initial log std "
            f"{overrides.get('init_log_std', INIT_LOG_STD[args.task])}, other SB3 defaults",
            "training_s_one_core": sum(m["wall_time_s"] for m in manifests),
            "this_call_s": time.perf_counter() - start,  # runs already done are reused
        },
        "max_return": maximum,
        "max_return_source": "task maximum" if MAX_RETURN[args.task] else "best test return",
        "methods": table,
        "eap_over_dr": eap / dr - 1 if dr else None,
        "eap_over_up": eap / up - 1 if up else None,
        "thesis": {"eap_over_dr": "0.60-1.16", "eap_over_up": "0.12-0.77", "best_horizon": 5},
        "testing_environments": testing,
    }
    if reference is not None:
        reference["normalised_return_mean"] = float(np.mean(reference["test_returns"])) / maximum
        result["reference_only"] = reference
    if args.task == "assistive":
        people = testing
        result["people_walk_20s"] = checked_people
        result["regions"] = people_regions(
            {**folders, **labelled_folders}, people, args.region_trials, sweep_root / "regions"
        )
        area = {m: result["regions"][m]["mean_area_N2"] for m in METHODS}
        result["region_eap_over_dr"] = area["eap"] / area["dr"] if area["dr"] else None
        result["region_eap_over_up"] = area["eap"] / area["up"] if area["up"] else None
        result["targets"] = {"region_eap_over_dr": 1.3, "region_eap_over_up": 1.0}
    if args.sensitivity:
        result["sensitivity"] = _sensitivity(args.task, folders)
        plot = args.results / f"transfer_{args.task}_sensitivity.png"
        _plot_sensitivity(result["sensitivity"], plot)
    path = write(f"transfer_{args.task}.json", result, args.results)
    if args.real is not None:
        real = real_robot(args.task, folders, args.real, told_in_range=args.told_in_range)
        real["budget"] = result["budget"]
        name = f"transfer_{args.task}_real{'_told-in-range' if args.told_in_range else ''}.json"
        print(f"real robot -> {write(name, real, args.results)}")
    _plot(runs, args.results / f"transfer_{args.task}.png", args.task)
    for key, row in table.items():
        print(f"{key:14s} normalised return {row['normalised_return_mean']:.3f} "
              f"+/- {row['normalised_return_std']:.3f}")  # fmt: skip
    if reference is not None:
        print(f"the reference alone normalised return {reference['normalised_return_mean']:.3f}")
    print(f"EAP over DR {result['eap_over_dr']:+.0%}, over UP {result['eap_over_up']:+.0%} "
          f"(thesis +60..116%, +12..77%) -> {path}")  # fmt: skip


#: The push study's push bands (N): the task's training pushes, and a band around the
#: testing people's idle boundary (their mean regions' radii 700-1000 N).
PUSH_BANDS = {"training": (0.0, 800.0), "boundary": (400.0, 1200.0)}
#: How much of each DR run's training the push study replays with the idle device.
CURVE_STEPS = 100_000
#: Seeds of each run the push study adds: on boundary pushes most episodes fall, and each
#: new episode walks its 1-7 s to the push, so such a run takes about twice as long.
PUSH_STUDY_SEEDS = 2
#: The runs the push study adds (DR, the first PUSH_STUDY_SEEDS seeds), by their settings:
#: trained on the boundary band, and so with three times the device's torque (chapter 4's
#: device-effect study: 30 N m hardly moves the person's servoed hips, 90 N m overcomes
#: them); with a privileged critic (it sees the person's full state, the push and every
#: parameter) and with rewards scaled to returns of order one (unscaled, the critic needs
#: some 40 PPO iterations to reach the returns' scale before it explains any of them), each
#: alone and together, and together on the boundary band at 90 N m, there also with the
#: idle device's rewards on the same start taken away (the return is then the device's
#: gain, without the push's share).
BOUNDARY = {"push_min": 400.0, "push_max": 1200.0}
PRIVILEGED_SCALED = {"critic": "privileged", "normalise_reward": True}
PUSH_STUDY_RUNS: dict[str, dict] = {
    "dr boundary-trained": {"task_options": BOUNDARY},
    "dr boundary-trained 90Nm": {"task_options": {**BOUNDARY, "torque_limit": 90.0}},
    "dr privileged-critic": {"critic": "privileged"},
    "dr scaled-rewards": {"normalise_reward": True},
    "dr privileged-critic scaled-rewards": PRIVILEGED_SCALED,
    "dr privileged-critic scaled-rewards boundary-trained 90Nm": {
        **PRIVILEGED_SCALED,
        "task_options": {**BOUNDARY, "torque_limit": 90.0},
    },
    "dr idle-baseline privileged-critic scaled-rewards boundary-trained 90Nm": {
        **PRIVILEGED_SCALED,
        "reward_baseline": "idle",
        "task_options": {**BOUNDARY, "torque_limit": 90.0},
    },
}


def _push_episodes(job: tuple) -> list[dict]:
    """One controller's episodes on one push band: (folder or 'zero', observed, people,
    episodes per person, (push_min, push_max)); a policy acts in its own task (its
    task_options, such as its torque limit), with the band's pushes."""
    import torch

    from fallsafe.methods.transfer.config import TASKS
    from fallsafe.methods.transfer.policy import TransferPolicy
    from fallsafe.methods.transfer.rollout import evaluate_episodes

    folder, observed, people, episodes, (low, high) = job
    torch.set_num_threads(1)
    options = {}
    if folder == "zero":
        act = ZeroAction(4).act
    else:
        policy, manifest = TransferPolicy.load(folder)
        act, options = policy.act, manifest["config"].get("task_options", {})
    environments = [person for person in people for _ in range(episodes)]
    return evaluate_episodes(
        TASKS["assistive"], observed, act, environments, seed=50_000,
        options={**options, "push_min": low, "push_max": high},
    )  # fmt: skip


def _idle_curve(job: tuple) -> list[dict]:
    """The idle device's learning curve on a DR run's own training episodes: (the run's
    folder, steps). The same environments, seeds and curve rows as the run's (the mean
    return of the last 100 episodes after each PPO iteration), zero torques."""
    from fallsafe.methods.transfer.config import TransferConfig
    from fallsafe.methods.transfer.envs import make_vec_env

    folder, steps = job
    manifest = json.loads((Path(folder) / "manifest.json").read_text())
    c = TransferConfig(**manifest["config"])
    venv = make_vec_env(
        c.task_id, [], manifest["environments"]["train"], c.n_envs, c.seed, c.task_options
    )
    venv.reset()
    returns: list[float] = []
    curve = []
    for iteration in range(steps // (c.n_envs * c.n_steps)):
        for _ in range(c.n_steps):
            *_, infos = venv.step(np.zeros((c.n_envs, venv.action_space.shape[0])))
            returns += [info["episode"]["r"] for info in infos if "episode" in info]
        steps_so_far = (iteration + 1) * c.n_envs * c.n_steps
        curve.append({"steps": steps_so_far, "mean_return": float(np.mean(returns[-100:]))})
    return curve


#: The critic table's figures: how soon the critic explains part of the returns, and how
#: much it explains early in training and at its end (PPO iterations).
CRITIC_EXPLAINS = 0.2
CRITIC_EARLY, CRITIC_LATE = 30, 20


def critic_explained_variance(controllers: dict[str, list[str]]) -> dict:
    """Per controller and run: the explained variance of the returns by the critic in each
    PPO update, as the run's TensorBoard logged it (SB3's train/explained_variance): the
    first iteration where it exceeds CRITIC_EXPLAINS, its mean over the first CRITIC_EARLY
    iterations and over the last CRITIC_LATE."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = {}
    for name, folders in controllers.items():
        rows = []
        for folder in folders:
            values: list[float] = []
            for events in sorted(Path(folder).glob("tensorboard/**/events.out.tfevents.*")):
                log = EventAccumulator(str(events))
                log.Reload()
                if "train/explained_variance" in log.Tags()["scalars"]:
                    values += [e.value for e in log.Scalars("train/explained_variance")]
            if not values:
                continue
            v = np.array(values)
            above = np.flatnonzero(v > CRITIC_EXPLAINS)
            rows.append({
                "run": Path(folder).name,
                "updates": len(v),
                "first_iteration_above": int(above[0]) + 1 if len(above) else None,
                "mean_early": float(v[:CRITIC_EARLY].mean()),
                "mean_late": float(v[-CRITIC_LATE:].mean()),
            })  # fmt: skip
        if rows:
            out[name] = rows
    return out


def training_curves(folders: dict[str, list[str]], steps: int) -> dict:
    """Per seed: the idle device's learning curve on DR's training episodes (`_idle_curve`,
    the first `steps`) beside DR's and UP's own (the same episodes: both draw them from the
    seed), their correlations, and each method's mean curve over the idle device's."""
    from fallsafe.evaluate.executor import run_jobs

    idle = list(run_jobs(_idle_curve, [(f, steps) for f in folders["dr"]], workers=2))
    out = {}
    for seed, curve in enumerate(idle):
        row: dict = {"idle": curve}
        base = np.array([c["mean_return"] for c in curve])
        for method in ("dr", "up"):
            own = json.loads((Path(folders[method][seed]) / "curve.json").read_text())
            values = np.array([c["mean_return"] for c in own[: len(curve)]])
            row[method] = own[: len(curve)]
            row[f"correlation_idle_{method}"] = float(np.corrcoef(base, values)[0, 1])
            row[f"{method}_over_idle_mean"] = float(np.mean(values / base))
        out[str(seed)] = row
        print(
            f"  seed {seed}: the idle device's curve on DR's episodes correlates "
            f"{row['correlation_idle_dr']:.2f} with DR's, {row['correlation_idle_up']:.2f} "
            f"with UP's; DR / idle {row['dr_over_idle_mean']:.3f}",
            flush=True,
        )
    return out


def cached_episodes(jobs: list[tuple], cache: Path) -> list[list[dict]]:
    """`_push_episodes` of each job, each read from `cache` when it holds that job's
    episodes with the same policy files, else run (two workers) and written there."""
    from fallsafe.evaluate.executor import run_jobs
    from fallsafe.files import write_json

    def key(job: tuple) -> dict:
        folder, observed, people, episodes, band = job
        return {
            "controller": folder, "policy_sha256": policy_fingerprint(folder),
            "observed": list(observed), "people": people, "episodes": episodes,
            "band": list(band),
        }  # fmt: skip

    keys = [key(job) for job in jobs]
    paths = [
        cache / f"{hashlib.sha256(json.dumps(k, sort_keys=True).encode()).hexdigest()[:16]}.json"
        for k in keys
    ]
    found: list = [None] * len(jobs)
    for i, (k, path) in enumerate(zip(keys, paths, strict=True)):
        if path.exists() and (saved := json.loads(path.read_text())).get("key") == k:
            found[i] = saved["episodes"]
    todo = [i for i, f in enumerate(found) if f is None]
    print(f"  {len(jobs) - len(todo)} of {len(jobs)} episode sets cached", flush=True)
    for i, result in zip(todo, run_jobs(_push_episodes, [jobs[i] for i in todo], workers=2),
                         strict=True):  # fmt: skip
        write_json(paths[i], {"key": keys[i], "episodes": result})
        found[i] = result
    return found


def push_study(
    controllers: dict[str, list[str]], testing: list[dict], episodes: int, cache: Path
) -> dict:
    """Falls and returns of each controller (name: folders, or ['zero'] for the idle
    device) on each of PUSH_BANDS, `episodes` 8 s episodes per person, one 50 ms pelvis
    push each (any direction, onset 1-7 s), deterministic actions: on the `testing`
    people, and on each run's own training people (the idle device on each seed's). The
    same pushes for every controller on the same people. Per controller and band: each
    run's fall fraction and mean return, their mean and spread, and the falls it prevents
    and causes against the idle device on the same pushes. Each controller's episodes
    are kept under `cache` (`cached_episodes`)."""

    runs = [(name, f) for name, folders in controllers.items() for f in folders if f != "zero"]
    manifests = {f: json.loads((Path(f) / "manifest.json").read_text()) for _, f in runs}
    seed_people = {}  # each seed's training people, as its runs drew them
    for m in manifests.values():
        seed_people.setdefault(m["config"]["seed"], m["environments"]["train"])
    jobs, keys = [], []
    for band_name, band in PUSH_BANDS.items():
        jobs.append(("zero", [], testing, episodes, band))
        keys.append((band_name, "testing", "idle", None))
        for seed, people in sorted(seed_people.items()):
            jobs.append(("zero", [], people, episodes, band))
            keys.append((band_name, "training", "idle", seed))
        for name, folder in runs:
            m = manifests[folder]
            for where, people in (("testing", testing), ("training", m["environments"]["train"])):
                jobs.append((folder, m["observed"], people, episodes, band))
                keys.append((band_name, where, name, m["config"]["seed"]))
    found: dict = {}
    for (band_name, where, name, seed), result in zip(
        keys, cached_episodes(jobs, cache), strict=True
    ):
        found.setdefault((band_name, where), {}).setdefault(name, []).append((seed, result))
    out: dict = {}
    for (band_name, where), by_name in found.items():
        idle = {seed: np.array([e["fell"] for e in r]) for seed, r in by_name["idle"]}
        table = {}
        for name, results in by_name.items():
            falls = np.array([[e["fell"] for e in r] for _, r in results])
            returns = np.array([[e["return"] for e in r] for _, r in results])
            # against the idle device on the same people and pushes
            base = np.array([idle[None if where == "testing" else s] for s, _ in results])
            table[name] = {
                "seeds": [s for s, _ in results],
                "fall_fraction_per_run": falls.mean(axis=1).tolist(),
                "fall_fraction_mean": float(falls.mean()),
                "idle_fall_fraction_same_people": float(base.mean()),
                "fall_fraction_std_over_runs": float(falls.mean(axis=1).std()),
                "mean_return_per_run": returns.mean(axis=1).tolist(),
                "mean_return_mean": float(returns.mean()),
                "falls_prevented_per_run": (base & ~falls).sum(axis=1).tolist(),
                "falls_caused_per_run": (~base & falls).sum(axis=1).tolist(),
            }
            print(
                f"  {where} people, {band_name} {PUSH_BANDS[band_name]} N, {name}: falls "
                f"{table[name]['fall_fraction_mean']:.3f}, return "
                f"{table[name]['mean_return_mean']:.1f}, prevented "
                f"{sum(table[name]['falls_prevented_per_run'])}, caused "
                f"{sum(table[name]['falls_caused_per_run'])}",
                flush=True,
            )
        out.setdefault(f"{where}_people", {})[band_name] = {
            "push_N": list(PUSH_BANDS[band_name]),
            "controllers": table,
        }
    out["episodes"] = {
        "per_person": episodes,
        "testing_people": len(testing),
        "training_people_per_seed": len(next(iter(seed_people.values()))),
        "seed": 50_000,
    }
    return out


def error_study_table(folders: list[str], states: int) -> dict:
    """`fallsafe.methods.transfer.error_study` for each EAP run, on the testing environments
    the current code draws, and each figure's mean and spread over the runs."""
    import torch

    from fallsafe.methods.transfer.error_study import error_study

    torch.set_num_threads(1)
    runs = []
    for folder in folders:
        manifest = json.loads((Path(folder) / "manifest.json").read_text())
        testing = testing_environments(TransferConfig(**manifest["config"]))
        runs.append(error_study(folder, states, testing=testing))
        print(f"  {folder}: {json.dumps(runs[-1]['test_return'])}")

    def spread(values: list[float]) -> dict:
        return {"mean": float(np.mean(values)), "std": float(np.std(values))}

    means = {
        "test_return": {
            k: spread([r["test_return"][k] for r in runs]) for k in runs[0]["test_return"]
        },
        "explained_fraction": {
            pool: {
                k: spread([r["explained_fraction"][pool][k] for r in runs])
                for k in row
                if k != "samples"
            }
            for pool, row in runs[0]["explained_fraction"].items()
        },
    }
    return {"runs": runs, "mean_over_runs": means}


class ZeroAction:
    """The reference gait alone: a policy whose every action is zero."""

    def __init__(self, size: int = 12):
        self.size = size

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), self.size))


#: Tasks whose zero action follows a reference gait: the reference alone is their baseline.
REFERENCE_TASKS = ("quadruped-in-place", "quadruped-walk", "quadruped")


def reference_only(task: str, testing: list[dict]) -> dict:
    """The zero action's returns (the reference gait through the servos, no policy) on the
    testing environments and the nominal one, episodes seeded as a run of seed 0's."""
    import gymnasium as gym

    from fallsafe.methods.transfer.config import TASKS
    from fallsafe.methods.transfer.rollout import evaluate_returns

    task_id = TASKS[task]
    zero = ZeroAction(gym.make(task_id).action_space.shape[0]).act
    return {
        "test_returns": evaluate_returns(task_id, [], zero, testing),
        "nominal_return": evaluate_returns(task_id, [], zero, [{}])[0],
    }


#: The thesis's tests of the real robot, as changes to its parameters: T1 a soft foam mat,
#: T2 an unknown 3.4 kg (7.5 lb) on the torso, T3 both.
REAL_TESTS = {
    "base": {},
    "T1_foam_mat": {"contact_stiffness": 300.0, "contact_damping": 30.0},
    "T2_load": {"torso_mass": 3.4},
    "T3_both": {"contact_stiffness": 300.0, "contact_damping": 30.0, "torso_mass": 3.4},
}


def real_robot(
    task: str,
    folders: dict[str, list[str]],
    sysid_json: Path,
    episodes: int = 3,
    told_in_range: bool = False,
) -> dict:
    """Each policy, and the reference gait alone (the zero action), under REAL_TESTS (the
    load adds to the torso's mass) on three robots:

    - the sysid benchmark's stand-in robot (its hidden values, its contact model, 25 ms
      sensing delay), the policies told the identified values (the nominal ones for what
      was not identified): the top-level `methods` and `reference_only`;
    - `identified_model`: the policies' own model (their contact model) with the
      identified values, told them;
    - `nominal_model`: their own model with its nominal values (the defaults, inside every
      training range; EAP's nominal environment), told them. A policy that does not walk
      here does not walk at all.

    `told_in_range`: the policies are told the identified values clipped into their
    training ranges (an identified value outside them is an input they never learnt).

    Per test: distance covered in 10 s (m), final yaw (deg), falls (of `episodes` per
    policy), and the mean tracking term exp(-20 |q - q_ref|) over each episode (the
    in-place task's score)."""
    import gymnasium as gym

    from fallsafe.methods.sysid.standin import SOLIMP, StandInRobot
    from fallsafe.methods.transfer.config import TASKS
    from fallsafe.methods.transfer.policy import TransferPolicy
    from fallsafe.sim.sensors import roll_pitch_yaw

    sysid = json.loads(Path(sysid_json).read_text())
    identified = {n: p["fitted"] for n, p in sysid["parameters"].items()}
    truth = {**StandInRobot(sysid["stand_in"]["seed"]).reveal(), "sensor_delay": 0.025}
    probe = gym.make(TASKS[task]).unwrapped
    nominal = {p.name: p.default for p in probe.parameters}
    nominal["sensor_delay"] = truth["sensor_delay"]
    train = probe.space.train
    probe.close()
    told = dict(identified)
    if told_in_range:
        told = {n: float(np.clip(v, train[n].low, train[n].high)) for n, v in told.items()}
    stand_in_model = {"elliptic_cones": True, "floor_solimp": SOLIMP}

    def scores(robot: dict, told: dict, contact_model: dict, task_id: str,
               observed: list[str], act, rows: dict) -> None:  # fmt: skip
        wrapped = gym.make(task_id, observed=observed, told=told, **contact_model)
        env = wrapped.unwrapped  # the task's own episode end (10 s)
        for name, change in REAL_TESTS.items():
            params = {**robot, **change}
            if "torso_mass" in change:
                params["torso_mass"] = robot["torso_mass"] + change["torso_mass"]
            for k in range(episodes):
                obs, info = env.reset(seed=k, options={"params": params})
                start = env.data.qpos[:2].copy()
                done, tracking = False, []
                while not done:
                    obs, _, terminated, truncated, info = env.step(act(obs))
                    tracking.append(info["tracking"])
                    done = terminated or truncated
                qpos = env.data.qpos
                rows[name]["tracking"].append(float(np.mean(tracking)))
                rows[name]["distance_m"].append(float(np.linalg.norm(qpos[:2] - start)))
                rows[name]["yaw_deg"].append(float(np.degrees(roll_pitch_yaw(qpos[3:7])[2])))
                rows[name]["falls"] += int(terminated)
                rows[name]["episodes"] += 1
        wrapped.close()

    agents = {m: [TransferPolicy.load(f) for f in paths] for m, paths in folders.items()}
    agents["reference_only"] = [(ZeroAction(), {"task": TASKS[task], "observed": []})]

    def on(robot: dict, told: dict, contact_model: dict) -> dict:
        table = {}
        for method, loaded in agents.items():
            rows = {
                name: {"distance_m": [], "yaw_deg": [], "tracking": [], "falls": 0, "episodes": 0}
                for name in REAL_TESTS
            }
            for policy, manifest in loaded:

                def act(obs: np.ndarray, policy=policy) -> np.ndarray:
                    return policy.act(obs[None])[0]

                task_id, observed = manifest["task"], manifest["observed"]
                scores(robot, told, contact_model, task_id, observed, act, rows)
            for row in rows.values():
                row["distance_mean_m"] = float(np.mean(row["distance_m"]))
                row["distance_std_m"] = float(np.std(row["distance_m"]))
                row["abs_yaw_mean_deg"] = float(np.mean(np.abs(row["yaw_deg"])))
                row["tracking_mean"] = float(np.mean(row["tracking"]))
            table[method] = rows
        return table

    stand_in = on(truth, told, stand_in_model)
    models = {
        "identified_model": on({**identified, "sensor_delay": truth["sensor_delay"]}, told, {}),
        "nominal_model": on(nominal, nominal, {}),
    }
    return {
        "identified": identified,
        "told": told,
        "tests": REAL_TESTS,
        "methods": {m: stand_in[m] for m in folders},
        "reference_only": stand_in["reference_only"],
        **{
            name: {
                "methods": {m: table[m] for m in folders},
                "reference_only": table["reference_only"],
            }
            for name, table in models.items()
        },
    }


def _sensitivity(task: str, folders: dict[str, list[str]]) -> dict:
    """Each method's return as each parameter sweeps its training and testing ranges, for
    every seed's policy: {"parameters": {name: unit, train and test ranges}, method:
    {name: {"values", "mean_return" (over seeds), "min_return", "max_return", "per_seed"}}}."""
    import gymnasium as gym

    from fallsafe.methods.transfer.policy import TransferPolicy
    from fallsafe.methods.transfer.sensitivity import sensitivity

    out: dict = {}
    for method in METHODS:
        per_seed = []
        for folder in folders[method]:
            policy, manifest = TransferPolicy.load(folder)
            space = gym.make(manifest["task"]).unwrapped.parameter_space()
            per_seed.append(sensitivity(manifest["task"], manifest["observed"], policy.act, space))
        out[method] = {
            name: {
                "values": per_seed[0][name]["values"],
                "mean_return": np.mean([r[name]["mean_return"] for r in per_seed], 0).tolist(),
                "min_return": np.min([r[name]["mean_return"] for r in per_seed], 0).tolist(),
                "max_return": np.max([r[name]["mean_return"] for r in per_seed], 0).tolist(),
                "per_seed": [r[name]["mean_return"] for r in per_seed],
            }
            for name in per_seed[0]
        }
    out["parameters"] = {
        name: {
            "unit": space.get(name).unit,
            "train": [space.train[name].low, space.train[name].high],
            "test": [space.test[name].low, space.test[name].high],
        }
        for name in space.names
    }
    out["seeds"] = len(folders[METHODS[0]])
    return out


def _plot_sensitivity(table: dict, path: Path) -> None:
    """One panel per parameter: each method's mean return over seeds with the band from
    the lowest to the highest seed; the training range shaded, the testing range hatched."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parameters = table["parameters"]
    methods = [m for m in ("eap", "dr", "up") if m in table]
    names = list(table[methods[0]])
    cols = 3
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.9 * rows), squeeze=False)
    styles = {"eap": ("o", "-"), "dr": ("s", "--"), "up": ("^", ":")}
    for ax, name in zip(axes.flat, names, strict=False):
        p = parameters[name]
        ax.axvspan(*p["train"], color="0.8", alpha=0.35, label="training range")
        ax.axvspan(*p["test"], fill=False, hatch="//", edgecolor="grey", lw=0, label="testing")
        for method in methods:
            row = table[method][name]
            marker, line = styles[method]
            ax.plot(row["values"], row["mean_return"], line, marker=marker, ms=4, label=method)
            ax.fill_between(row["values"], row["min_return"], row["max_return"], alpha=0.15)
        ax.set_xlabel(f"{name} ({p['unit']})" if p["unit"] else name, fontsize=8)
        ax.tick_params(labelsize=7)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=5, fontsize=8)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    fig.supylabel(f"return (mean and range over {table['seeds']} seeds)", fontsize=9)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _splits(task: str, n: int) -> list[list[str]]:
    import gymnasium as gym

    import fallsafe.tasks  # noqa: F401
    from fallsafe.methods.transfer.config import TASKS

    space = gym.make(TASKS[task]).unwrapped.parameter_space()
    rng = np.random.default_rng(2021)
    size = len(space.subset(True))
    return [sorted(rng.choice(space.names, size=size, replace=False).tolist()) for _ in range(n)]


def _plot_training_curves(curves: dict, path: Path) -> None:
    """One panel per seed: the idle device's learning curve on DR's training episodes
    beside DR's and UP's own."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves), figsize=(3.2 * len(curves), 2.8), sharey=True)
    for ax, (seed, row) in zip(np.atleast_1d(axes), curves.items(), strict=True):
        for name, style in (("idle", "k-"), ("dr", "C1--"), ("up", "C2:")):
            steps = [c["steps"] for c in row[name]]
            ax.plot(steps, [c["mean_return"] for c in row[name]], style, label=name, lw=1.4)
        ax.set_title(f"seed {seed}: r = {row['correlation_idle_dr']:.2f} (idle, DR)", fontsize=9)
        ax.set_xlabel("environment steps", fontsize=8)
        ax.tick_params(labelsize=7)
    np.atleast_1d(axes)[0].set_ylabel("mean return, last 100 episodes", fontsize=8)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.suptitle("the idle device on DR's own training episodes", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot(runs: dict[str, list[dict]], path: Path, task: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for key, ms in runs.items():
        if " " in key:  # the ablations would crowd the three methods' curves
            continue
        curves = [m["curve"] for m in ms if m.get("curve")]
        if not curves:
            continue
        grid = np.linspace(0, min(c[-1]["steps"] for c in curves), 50)
        ys = [np.interp(grid, [r["steps"] for r in c], [r["mean_return"] for r in c])
              for c in curves]  # fmt: skip
        mean, std = np.mean(ys, axis=0), np.std(ys, axis=0)
        ax.plot(grid, mean, label=key)
        ax.fill_between(grid, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("environment steps (EAP: error samples included)")
    ax.set_ylabel("training return")
    ax.set_title(task)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
