"""Where the safe-falling policy loses to the planner: its contact choices, its actions and
its critics, decision by decision, measured against the planner's values.

At each decision of the policy's own fall from a state s, the planner gives Q(s, c, a),
the fall score of making contact c with action a and planning the rest, over its grid
(`DynamicProgrammingPlanner.action_values`). Scored in one query, the grid's values share
the planner's memo (a state-grid cell holds the value of the first state met in it), and
the best of many such values is optimistic: up to 0.03 above what the same action scores
alone. So each contact's best `RESCORED` grid actions are scored again, one query each, as
the policy's own action is, and with Q*(s, c) the best of those:

- choice loss = max_c Q*(s, c) - Q*(s, c_policy): what choosing the policy's contact costs
  when both then act as well as the planner;
- action loss = Q*(s, c_policy) - Q(s, c_policy, a_policy): what the actor's action costs
  against the planner's best action for that contact (negative: the actor does better
  than the grid);
- critic error = V_c(s) - Q*(s, c) over the contacts the graph allows (the critics learn a
  discounted score, so a discount below 1 shows as a negative error that grows with the
  contacts still to come).
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import torch

from fallsafe.methods.falling.abstract import (
    CONTACT_NAMES,
    AbstractFallModel,
    sample_initial_states,
)
from fallsafe.methods.falling.config import PlannerGrid
from fallsafe.methods.falling.mixture import MixtureOfActorCritics
from fallsafe.methods.falling.planner import DynamicProgrammingPlanner
from fallsafe.methods.falling.train import policy_fall

RESCORED = 3  # grid actions per contact scored again alone
CONTENDER_MARGIN = 0.05  # contacts this far below the best grid value cannot be best alone


def _alone(planner: DynamicProgrammingPlanner, state, contact: int, action: np.ndarray) -> float:
    """Q(s, c, a) in a query of its own."""
    return float(planner.action_values(state, action[None], np.array([contact]))[2][0])


def diagnose(
    net: MixtureOfActorCritics,
    states: int = 200,
    seed: int = 0,
    grid: PlannerGrid | None = None,
    model: AbstractFallModel | None = None,
) -> dict[str, Any]:
    """Per decision stage (first contact choice, second, ...): how often the policy picks
    the planner's contact, the mean choice and action losses, and the critics' error."""
    torch.set_num_threads(1)
    model = model or AbstractFallModel()
    grid = grid or PlannerGrid()
    planner = DynamicProgrammingPlanner.on_grid(grid, model)
    rows: list[dict[str, Any]] = []
    greedy = net.greedy()
    for start in sample_initial_states(np.random.default_rng(seed), states):
        fall = policy_fall(greedy, model, start)
        for stage, state in enumerate(fall.states):
            contacts, actions, q = planner.action_values(state)
            chosen, action = fall.contacts[stage], fall.actions[stage]
            best = {}
            for c in np.unique(contacts):
                mine = np.flatnonzero(contacts == c)
                if q[mine].max() < q.max() - CONTENDER_MARGIN and c != chosen:
                    best[int(c)] = float(q[mine].max())  # far behind: no need to rescore
                    continue
                top = mine[np.argsort(-q[mine], kind="stable")[:RESCORED]]
                best[int(c)] = max(_alone(planner, state, int(c), actions[i]) for i in top)
            q_policy = _alone(planner, state, chosen, action)
            with torch.no_grad():
                values = net.values(torch.as_tensor(net.observe(state, model))[None])[0].numpy()
            planner_contact = max(best, key=best.get)
            rows.append(
                {
                    "stage": stage,
                    "policy_contact": CONTACT_NAMES[chosen],
                    "planner_contact": CONTACT_NAMES[planner_contact],
                    "choice_loss": best[planner_contact] - best[chosen],
                    "action_loss": best[chosen] - q_policy,
                    "critic_error": [float(values[c]) - v for c, v in best.items()],
                }
            )
    stages = []
    for stage in sorted({r["stage"] for r in rows}):
        at = [r for r in rows if r["stage"] == stage]
        choice = np.array([r["choice_loss"] for r in at])
        action = np.array([r["action_loss"] for r in at])
        error = np.concatenate([r["critic_error"] for r in at])
        stages.append(
            {
                "stage": stage,
                "decisions": len(at),
                "same_contact_as_planner": float(
                    np.mean([r["policy_contact"] == r["planner_contact"] for r in at])
                ),
                "choice_loss_mean": float(choice.mean()),
                "action_loss_mean": float(action.mean()),
                "action_worse_fraction": float(np.mean(action > 1e-3)),
                "action_better_fraction": float(np.mean(action < -1e-3)),
                "critic_error_mean": float(error.mean()),
                "critic_error_abs_mean": float(np.abs(error).mean()),
                "policy_contacts": dict(Counter(r["policy_contact"] for r in at)),
                "planner_contacts": dict(Counter(r["planner_contact"] for r in at)),
            }
        )
    return {
        "states": states,
        "seed": seed,
        "planner_grid": grid.model_dump(),
        "choice_loss_total": float(sum(r["choice_loss"] for r in rows) / states),
        "action_loss_total": float(sum(r["action_loss"] for r in rows) / states),
        "stages": stages,
    }
