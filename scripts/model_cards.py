"""Write each shipped policy's model card: src/fallsafe/policies/<family>/<name>/README.md.

A card says what the policy does, the task and settings it was trained on (with the
command and config that reproduce it), its measured figures beside the thesis's, and the
commands that evaluate, record and report it. Everything but the family's description
and the thesis's figures comes from the policy's own manifest (or predictor card).
`--check` changes nothing and exits 1 if a card is out of date.

    python scripts/model_cards.py [--check]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import yaml

from fallsafe import policies

# Per family: what its policies do, the command that trains one, the thesis's figures,
# and how a user evaluates and records one ({name}: the policy's name, {slug}: a file stem).
FAMILIES: dict[str, dict[str, str]] = {
    "balance": {
        "what": "A residual PPO policy for the COMAN-like humanoid standing on flat ground: "
        "it adds joint torques to the LQR balance controller (in the stepping problem, the "
        "LQR handing over to a whole-body stepping controller) so that the robot survives "
        "larger torso pushes (thesis 3.2, push recovery with residual learning and "
        "adaptive push sampling). The method "
        "names how training pushes are drawn: `naive` (no model-based controller), "
        "`uniform` (uniform magnitudes), `adaptive` (the sampler that follows the region's "
        "boundary).",
        "train": "balance",
        "thesis": "Thesis: the residual policy on the model-based controller enlarges the "
        "stability region, and adaptive push sampling gives the largest region of the three "
        "samplers.",
        "evaluate": "fallsafe evaluate region --controller {name} --video --out runs/{slug}",
        "record": "fallsafe record --policy {name} --push 0:60:0.2 --out runs/{slug}.mp4",
        "benchmark": "python benchmarks/balance.py",
    },
    "falling": {
        "what": "The safe-falling mixture of actor-critics for the BioloidGP-like robot: one "
        "actor-critic per body part that may touch the ground next; the critic with the "
        "highest value picks the next contact and its actor the stopping pose (thesis 3.1). "
        "It acts on the abstract tipping-pendulum model, and on the full robot through "
        "inverse kinematics.",
        "train": "falling",
        "thesis": "Thesis: mean fall score 0.809 against the dynamic-programming planner's "
        "0.778 on the abstract model, better than the planner on 64% of states, 50-400 "
        "times faster per decision.",
        "evaluate": "fallsafe evaluate falling --policy {name} --video --out runs/{slug}",
        "record": "",
        "benchmark": "python benchmarks/falling.py",
    },
    "relay": {
        "what": "A relay graph of PPO policies (thesis 3.3): each node is a policy trained to "
        "bring the agent into the next node's zone (its value above a threshold), learned "
        "backward from the task's easy start (AUTO); at run time the controller hands over "
        "to the node whose zone the state is in.",
        "train": "relay",
        "thesis": "Thesis: AUTO and MANUAL relay networks reach the task from starts where "
        "a single policy fails, AUTO with fewer samples than MANUAL, and both above the "
        "no-relay, curriculum and one-policy baselines.",
        "evaluate": "",
        "record": "fallsafe record --policy {name} --seconds 10 --out runs/{slug}.mp4",
        "benchmark": "python benchmarks/relay.py --task {task_short}",
    },
    "transfer": {
        "what": "A zero-shot transfer policy (thesis chapter 5) trained on a range of "
        "dynamics and tested on unseen ones: `eap` is the error-aware policy (it observes "
        "the observable parameters and a learned estimate of its own error), `dr` domain "
        "randomisation, `up` the universal policy given the observable parameters.",
        "train": "transfer",
        "thesis": "Thesis: EAP's zero-shot return on unseen dynamics is 60-116% above DR's "
        "and 12-77% above UP's.",
        "evaluate": "",
        "record": "fallsafe record --policy {name} --seconds 10 --out runs/{slug}.mp4",
        "benchmark": "python benchmarks/transfer.py --task {task_short}",
    },
    "walking": {
        "what": "The human walking policy (thesis 4.3): PPO imitation of a reference gait "
        "cycle by a full-body human model with a person's sensing delay, on people drawn "
        "from anthropometric ranges; the human under the hip exoskeleton.",
        "train": "human-walk",
        "thesis": "Thesis: hip and knee curves close to the normative gait, foot placement "
        "after pushes close to a linear model, and a human that falls to pushes within "
        "0-800 N (50 ms at the pelvis).",
        "evaluate": "fallsafe evaluate gait --policy {name} --out runs/{slug}",
        "record": "fallsafe record --policy {name} --push 90:400:0.05 --onset 2 "
        "--out runs/{slug}.mp4",
        "benchmark": "python benchmarks/human_walk.py",
    },
    "assist": {
        "what": "The hip exoskeleton's fall predictor (thesis 4.3): an RBF support-vector "
        "machine in a scikit-learn pipeline with its scaler, on the device's own delayed "
        "sensor readings, that fires when the wearer is about to fall and switches the "
        "recovery policy on.",
        "train": "fall-predictor",
        "thesis": "Thesis: 94% cross-validated accuracy.",
        "evaluate": "fallsafe evaluate device --predictor {name} "
        "--policy runs/recovery --out runs/{slug}  # runs/recovery: `fallsafe train recovery`",
        "record": "",
        "benchmark": "python benchmarks/assist.py",
    },
    "recovery": {
        "what": "The hip exoskeleton's recovery policy (thesis 4.3): PPO (MLP 64 x 64) on the "
        "device's own delayed sensor readings, adding hip torques (30 N m at most) while the "
        "human policy walks; the fall predictor switches it on. On the benchmark it does not "
        "enlarge the human's stability region (docs/assist.md says why).",
        "train": "recovery",
        "thesis": "Thesis: the device enlarges the stability region by 35%.",
        "evaluate": "fallsafe evaluate device --policy {name} --predictor assist/both-2d "
        "--out runs/{slug}",
        "record": "",
        "benchmark": "python benchmarks/assist.py",
    },
}

#: what a policy does, where it differs from its family's
WHAT = {
    "walking/people": "The human walking policy for chapter 5's people (thesis 5.4): the "
    "shipped `walking/human` fine-tuned on people drawn from the training and testing "
    "ranges together, body figures and hidden dynamics (joint damping, torque limit, PD "
    "gains, sensing delay) alike. `fallsafe/AssistiveTransfer-v0` walks its people with "
    "it; the chapter-4 person's walker stays `walking/human`.",
}

#: metrics that a card shows, per family (dotted keys into the manifest's metrics)
SHOWN = {
    "balance": ["region.area_N2", "mean_thesis_return_last_5", "success_rate_last_5"],
    "falling": [
        "policy_mean_reward",
        "dp_mean_reward",
        "policy_mean_max_impulse",
        "dp_mean_max_impulse",
        "eval_states",
    ],  # fmt: skip
    "relay": ["mean_return", "success_rate"],
    "transfer": ["test_normalised_return", "test_mean_return", "nominal_return"],
    "walking": ["survived_last_5", "mean_seconds_last_5", "mean_return_last_5"],
    "assist": [
        "cv_accuracy",
        "cv_accuracy_by_walk",
        "unseen_bodies.accuracy",
        "unseen_bodies.precision_falls",
        "unseen_bodies.recall_falls",
        "lead_time.median_lead_time_s",
        "false_alarms.alarms_per_minute",
        "prediction_time_ms",
    ],  # fmt: skip
    "recovery": ["fell_last_5", "mean_return_last_5"],
}

TASK_SHORT = {
    "fallsafe/CartpoleSwingUp-v0": "cartpole",
    "fallsafe/HopperGetUp-v1": "hopper",
    "fallsafe/Cartpole-v0": "cartpole",
    "fallsafe/Hopper-v0": "hopper",
    "fallsafe/Walker2d-v0": "walker2d",
}


def _value(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return json.dumps(value) if isinstance(value, list | dict) else str(value)


def card(name: str) -> str:
    data = policies.card(name)
    # A folder's family, unless its method has a family of its own (assist/ holds both the
    # fall predictor and the recovery policy).
    family = data.get("method") if data.get("method") in FAMILIES else name.split("/")[0]
    info = FAMILIES[family]
    task = data.get("task")
    fill = {"name": name, "slug": name.replace("/", "-"), "task_short": TASK_SHORT.get(task, "")}
    config = data.get("config") or {}
    lines = [
        f"# {name}",
        "",
        "<!-- generated by scripts/model_cards.py from this folder's manifest; do not edit -->",
        "",
        "## What it does",
        "",
        WHAT.get(name, info["what"]),
        "",
        "## Task and settings",
        "",
        f"- method: `{data.get('method')}`" + (f", task `{task}`" if task else ""),
    ]
    if data.get("task_kwargs"):
        args = ", ".join(f"{k}={_value(v)}" for k, v in data["task_kwargs"].items())
        lines.append(f"- task arguments: {args}")
    if data.get("model"):
        lines.append(f"- model: {data['model']}")
    steps = data.get("steps")
    unit = data.get("steps_unit", "steps")
    wall = data.get("wall_time_s")
    resumed = data.get("resumed_at_iterations")
    lines.append(
        f"- trained {steps:,} {unit}" * bool(steps)
        + (f" in {wall / 60:.0f} min" if wall else "")
        + f", seed {data.get('seed', 0)}"
        + (f", resumed at iterations {resumed}" if resumed else ", not resumed")
    )
    versions = data.get("versions") or {}
    if versions:
        lines.append("- versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))
    lines.append("")
    init_file = policies.shipped(name) / "init_manifest.json"
    start = config.get("init_policy")
    if start and policies.is_shipped(start) and not Path(start).exists():
        lines += [
            f"Its weights start from the shipped `{start}` (`init_policy`; its own card says "
            "how it was trained and its manifest is `init_manifest.json` here); then save "
            "the settings below as `config.yaml` and",
            "",
        ]
    elif start and init_file.is_file():
        # A fine-tuned policy: its starting weights come from a run of their own.
        init = json.loads(init_file.read_text())
        lines += [
            "Its weights start from another run's (`init_policy`), whose manifest is "
            "`init_manifest.json` here: save that run's settings below as `init.yaml` and "
            "train it first,",
            "",
            "```bash",
            f"fallsafe train {info['train']} --config init.yaml --out {config['init_policy']}",
            "```",
            "",
            "```yaml",
            yaml.safe_dump(init.get("config") or {}, sort_keys=False).rstrip(),
            "```",
            "",
            f"({init.get('steps', 0):,} steps in {init.get('wall_time_s', 0) / 3600:.1f} h, "
            f"resumed at iterations {init.get('resumed_at_iterations') or []}), then",
            "",
        ]
    else:
        lines += ["Reproduce it: save the settings below as `config.yaml`, then", ""]
    lines += [
        "```bash",
        f"fallsafe train {info['train']} --config config.yaml --out runs/{fill['slug']}",
        "```",
        "",
        "```yaml",
        yaml.safe_dump(config, sort_keys=False).rstrip(),
        "```",
        "",
        "## Measured",
        "",
        "| metric | value |",
        "|---|---|",
    ]
    metrics = data.get("metrics") or {}
    for key in SHOWN[family]:
        value = policies.metric(metrics, key)
        if value is not None:
            lines.append(f"| {key} | {_value(value)} |")
    region = metrics.get("region") if isinstance(metrics.get("region"), dict) else None
    if region and "max_force_N" in region:
        forces = ", ".join(
            f"{a:g}: {f:.0f}"
            for a, f in zip(region["directions_deg"], region["max_force_N"], strict=True)
        )
        lines.append(f"| region.max_force_N by direction (deg: N) | {forces} |")
    gait_file = policies.shipped(name) / "gait.json"
    if gait_file.is_file():  # the walker's validation, `fallsafe evaluate gait`
        gait = json.loads(gait_file.read_text())
        for joint, m in gait.get("curve_metrics", {}).items():
            for against, v in m.items():
                r = _value(v["correlation"])
                lines.append(f"| gait: {joint} r {against}, heel-strike cycles | {r} |")
        for key, v in (gait.get("spatiotemporal") or {}).items():
            lines.append(f"| gait: {key} | {_value(v)} |")
        region = gait.get("region") or {}
        if "max_force_N" in region:
            forces = ", ".join(
                f"{a:g}: {f:.0f}"
                for a, f in zip(region["directions_deg"], region["max_force_N"], strict=True)
            )
            lines.append(f"| gait: human-alone region, largest push (deg: N) | {forces} |")
    lines += [
        "",
        f"{info['thesis']} The comparison over seeds and methods: "
        f"`{info['benchmark'].format(**fill)}` (benchmarks/README.md).",
        "",
        "## Use it",
        "",
        "```bash",
    ]
    if info["evaluate"]:
        lines.append(info["evaluate"].format(**fill))
    if info["record"]:
        lines.append(info["record"].format(**fill))
    lines += [
        f"fallsafe report {name} --out runs/{fill['slug']}.html",
        "```",
        "",
        "```python",
        "import fallsafe.policies",
        "",
        f'policy = fallsafe.policies.load("{name}")',
        "```",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a card is stale")
    args = parser.parse_args()
    stale = []
    for name in policies.names():
        path = policies.shipped(name) / "README.md"
        text = card(name)
        if path.is_file() and path.read_text() == text:
            continue
        stale.append(name)
        if not args.check:
            path.write_text(text)
    if args.check and stale:
        print(f"model cards out of date: {', '.join(stale)}; run scripts/model_cards.py")
        sys.exit(1)
    done = "stale" if args.check else "written"
    print(f"{len(stale)} of {len(policies.names())} model cards {done}")


if __name__ == "__main__":
    main()
