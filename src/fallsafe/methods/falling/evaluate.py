"""The evaluation of safe falling: the policy against the planner, abstract and full-body.

`compare_abstract` falls both from the same random initial states on the abstract model;
the planner plans each fall from scratch (an empty memo), as it would online.
`compare_full_body` runs the thesis's three pushed stances on the robot with no plan
(the servos hold the pose), the planner's and the policy's. `write_report` writes
`falling.json` and its plots.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from fallsafe.files import write_json
from fallsafe.methods.falling.abstract import AbstractFallModel, sample_initial_states
from fallsafe.methods.falling.config import PlannerGrid
from fallsafe.methods.falling.fullbody import SCENARIOS, FullBodyFall
from fallsafe.methods.falling.mixture import MixtureOfActorCritics
from fallsafe.methods.falling.planner import DynamicProgrammingPlanner
from fallsafe.methods.falling.train import policy_fall

THESIS = {
    "policy_mean_reward": 0.8093,
    "dp_mean_reward": 0.7784,
    "policy_mean_max_impulse": 0.2540,
    "dp_mean_max_impulse": 0.2997,
    "policy_better_fraction": 0.64,
    "policy_ms": 0.8,
    "ik_ms": 25.0,
    "dp_ms": "1000-10000",
}


def against_planner(policy: np.ndarray, planner: np.ndarray) -> dict[str, float]:
    """The fractions of states where the policy's fall score beats the planner's, and where
    it is not worse (to 1e-9)."""
    return {
        "policy_better_fraction": float(np.mean(policy > planner + 1e-9)),
        "policy_not_worse_fraction": float(np.mean(policy >= planner - 1e-9)),
    }


def compare_abstract(
    net: MixtureOfActorCritics,
    states: int = 1000,
    seed: int = 0,
    grid: PlannerGrid | None = None,
    model: AbstractFallModel | None = None,
) -> dict[str, Any]:
    """Policy and planner from the same `states` initial states (seeded)."""
    torch.set_num_threads(1)
    model = model or AbstractFallModel()
    grid = grid or PlannerGrid()
    starts = sample_initial_states(np.random.default_rng(seed), states)
    greedy = net.greedy()
    policy_rewards, policy_impulses, dp_rewards, dp_impulses, dp_s = [], [], [], [], []
    for s in starts:
        fall = policy_fall(greedy, model, s)
        policy_rewards.append(fall.reward)
        policy_impulses.append(fall.max_impulse)
        plan = DynamicProgrammingPlanner.on_grid(grid, model).plan(s)
        dp_rewards.append(plan.reward)
        dp_impulses.append(plan.max_impulse)
        dp_s.append(plan.planning_s)
    obs = [greedy.observe(s, model) for s in starts[:200]]
    # The decision as shipped (NumPy) and the network's own, in interleaved rounds.
    decision_ms: dict[str, list[float]] = {"numpy": [], "torch": []}
    for _ in range(3):
        for name, act in (("numpy", greedy.act), ("torch", net.act)):
            start = time.perf_counter()
            for o, s in zip(obs, starts, strict=False):
                act(o, model.graph[s.contact])
            decision_ms[name].append((time.perf_counter() - start) / len(obs) * 1e3)
    policy_ms = min(decision_ms["numpy"])
    p, d = np.array(policy_rewards), np.array(dp_rewards)
    return {
        "states": states,
        "seed": seed,
        "planner_grid": grid.model_dump(),
        "policy_mean_reward": float(p.mean()),
        "dp_mean_reward": float(d.mean()),
        "policy_mean_max_impulse": float(np.mean(policy_impulses)),
        "dp_mean_max_impulse": float(np.mean(dp_impulses)),
        **against_planner(p, d),
        "policy_ms": policy_ms,
        "policy_ms_torch": min(decision_ms["torch"]),
        "dp_ms": float(np.mean(dp_s) * 1e3),
        "dp_ms_max": float(np.max(dp_s) * 1e3),
        "policy_rewards": p.round(5).tolist(),
        "dp_rewards": d.round(5).tolist(),
    }


#: the pushes of each scenario, as multiples of its own (the smallest that topples it)
PUSH_SCALES = (1.0, 1.15, 1.3)


def _full_body_controllers(
    net: MixtureOfActorCritics, grid: PlannerGrid | None
) -> tuple[AbstractFallModel, list[tuple[str, Any]]]:
    """The abstract model and the full-body falls' deciders: no plan, the planner, the policy."""
    torch.set_num_threads(1)
    model = AbstractFallModel()
    planner = DynamicProgrammingPlanner.on_grid(grid or PlannerGrid(), model)
    greedy = net.greedy()

    def policy(s):
        contact, action, _ = greedy.act(greedy.observe(s, model), model.graph[s.contact])
        return contact, action

    return model, [("unplanned", None), ("dp", planner.act), ("policy", policy)]


def compare_full_body(
    net: MixtureOfActorCritics,
    grid: PlannerGrid | None = None,
    push_scales: tuple[float, ...] = PUSH_SCALES,
) -> list[dict[str, Any]]:
    """The three scenarios with no plan, the planner's and the policy's, each pushed with
    every multiple in `push_scales` of its own push (a row per fall, `push_scale` in it)."""
    model, controllers = _full_body_controllers(net, grid)
    rows = []
    for base in SCENARIOS.values():
        for scale in push_scales:
            scenario = replace(base, push_N=base.push_N * scale)
            fall = FullBodyFall(scenario, model)
            for name, decide in controllers:
                row = fall.run(decide, name).to_json()
                row["push_scale"] = scale
                row["push_N"] = scenario.push_N
                row["push_Ns"] = scenario.push_N * scenario.push_duration
                row["thesis_max_impulse_Ns"] = scenario.thesis_max_impulse.get(name)
                rows.append(row)
    return rows


class _FallFrames:
    """`FullBodyFall.run`'s on_step: a captioned frame every `every` physics steps."""

    def __init__(self, fall: FullBodyFall, video, every: int, title: str) -> None:
        from fallsafe.bodies import bioloid

        self.fall, self.video, self.every, self.title = fall, video, every, title
        self.torso = bioloid.TORSO
        self.renderer = None
        self.steps = 0

    def __call__(self, data, push) -> None:
        from fallsafe.report.video import FrameRenderer

        if self.renderer is None:
            self.renderer = FrameRenderer(self.fall.model, data, self.torso)
        if self.steps % self.every == 0:
            body = self.fall.model.body(self.torso).id
            arrow = (push, body) if push.is_active(data.time) else None
            lines = [self.title, f"t = {data.time:5.2f} s"]
            self.video.send(self.renderer.frame(data, lines, arrow))
        self.steps += 1

    def close(self) -> None:
        if self.renderer is not None:
            self.renderer.close()


def record_full_body(
    net: MixtureOfActorCritics,
    out: Path,
    grid: PlannerGrid | None = None,
    scenarios: Sequence[str] | None = None,
) -> list[tuple[Path, float]]:
    """A video of each scenario's fall (its own push; all of `SCENARIOS` by default) with
    no plan, the planner's and the policy's, `out/videos/<scenario>_<controller>.mp4`;
    returns (file, largest impulse) of each."""
    from fallsafe.report.video import MAX_FPS, Mp4Writer

    model, controllers = _full_body_controllers(net, grid)
    written = []
    for scenario in (SCENARIOS[n] for n in scenarios or SCENARIOS):
        fall = FullBodyFall(scenario, model)
        dt = fall.model.opt.timestep
        every = max(1, round(1.0 / (MAX_FPS * dt)))
        for name, decide in controllers:
            path = out / "videos" / f"{scenario.name}_{name}.mp4"
            title = f"{scenario.name.replace('_', ' ')}, pushed {scenario.push_N:g} N: {name}"
            with Mp4Writer(path, fps=1.0 / (every * dt)) as video:
                frames = _FallFrames(fall, video, every, title)
                try:
                    result = fall.run(decide, name, on_step=frames)
                finally:
                    frames.close()
            written.append((path, result.max_impulse))
    return written


def write_report(out: Path, abstract: dict[str, Any], scenarios: list[dict[str, Any]]) -> dict:
    """falling.json, rewards.png (histogram) and scenarios.png under `out`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    policy = [r for r in scenarios if r["controller"] == "policy"]
    ik_ms = [r["ik_ms"] for r in policy if r["ik_ms"] is not None]
    report = {
        **{k: v for k, v in abstract.items() if not k.endswith("_rewards")},
        "ik_ms": float(np.mean(ik_ms)) if ik_ms else None,
        "arrest_check_ms": float(np.mean([r["arrest_check_ms"] or 0.0 for r in policy]))
        if policy
        else None,
        "scenarios": scenarios,
        "thesis": THESIS,
    }
    report["dp_over_policy_time"] = abstract["dp_ms"] / (
        abstract["policy_ms"] + (report["ik_ms"] or 0.0)
    )
    write_json(out / "falling.json", report)
    write_json(out / "rewards.json", {k: abstract[k] for k in ("policy_rewards", "dp_rewards")})

    fig, ax = plt.subplots(figsize=(6, 3.5))
    bins = np.linspace(0, 1, 41)
    ax.hist(abstract["dp_rewards"], bins, alpha=0.6, label=f"DP ({abstract['dp_mean_reward']:.3f})")
    ax.hist(
        abstract["policy_rewards"], bins, alpha=0.6,
        label=f"policy ({abstract['policy_mean_reward']:.3f})",
    )  # fmt: skip
    ax.set_xlabel("fall score 1 / (1 + largest impulse)")
    ax.set_ylabel("initial states")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "rewards.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    names = [n for n in SCENARIOS if any(r["scenario"] == n for r in scenarios)]
    scales = sorted({r.get("push_scale", 1.0) for r in scenarios})
    for i, controller in enumerate(("unplanned", "dp", "policy")):
        x = np.arange(len(names)) + 0.27 * (i - 1)
        values = [
            [r["max_impulse_Ns"] for r in scenarios
             if r["scenario"] == n and r["controller"] == controller]
            for n in names
        ]  # fmt: skip
        means = [np.mean(v) for v in values]
        spread = [[m - min(v) for m, v in zip(means, values, strict=True)],
                  [max(v) - m for m, v in zip(means, values, strict=True)]]  # fmt: skip
        ax.bar(x, means, 0.27, yerr=spread, capsize=3, label=controller, alpha=0.8)
        for xi, v in zip(x, values, strict=True):
            ax.scatter([xi] * len(v), v, s=9, color="black", zorder=3)
    ax.set_xticks(range(len(names)), [n.replace("_", " ") for n in names])
    ax.set_ylabel("largest contact impulse (N s)")
    ax.set_title(
        f"Full-body falls: mean, range and each of {len(scales)} pushes "
        f"({', '.join(f'{s:g}' for s in scales)} x the smallest that topples)",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "scenarios.png", dpi=120)
    plt.close(fig)
    return report
