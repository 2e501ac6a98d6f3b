"""The dynamic-programming fall planner of Ha & Liu 2015, the baseline of the policy.

For a given initial state it searches contact sequences and discretised actions to
maximise the smallest reward 1 / (1 + j) along the fall, which minimises the largest
impulse. Each node of the search rolls out every (next contact, action) pair of the
contact graph at once (`AbstractFallModel.phase` is batched). Values are memoised on a
grid of states (`state_points` per dimension: theta, theta_dot, r) and the number of
impacts so far, for one query (a plan, a value or an act): a cell's value is that of the
first state the search meets in it, so a memo kept across queries would make one answer
depend on the questions asked before it. `memo=False` searches exactly (no grid), which
tests compare with brute force.

Within a node, children are visited in decreasing order of their own reward: a child
whose impact reward is no better than the best value found so far cannot improve on it
(the value is a minimum along the fall), so the rest are skipped without changing the
result.
"""

from __future__ import annotations

import itertools
import math
import time

import numpy as np

from fallsafe.methods.falling.abstract import (
    IMPACT,
    AbstractFallModel,
    FallPlan,
    FallState,
    run_fall,
)
from fallsafe.methods.falling.config import PlannerGrid


class DynamicProgrammingPlanner:
    """Search over discretised stoppers (theta2, r2) and leg changes dr."""

    def __init__(
        self,
        model: AbstractFallModel | None = None,
        theta2_points: int = 21,
        r2_points: int = 3,
        dr_points: int = 3,
        state_points: int = 21,
        memo: bool = True,
        state_low: tuple[float, float, float] = (-math.pi / 2, 0.0, 0.04),
        state_high: tuple[float, float, float] = (math.pi / 2, 12.0, 0.22),
    ) -> None:
        for name, n in (
            ("theta2_points", theta2_points),
            ("r2_points", r2_points),
            ("dr_points", dr_points),
            ("state_points", state_points),
        ):
            if n < 1:
                raise ValueError(f"{name} must be at least 1, got {n}")
        self.model = model or AbstractFallModel()
        self.points = (dr_points, theta2_points, r2_points)
        self.state_points = state_points
        self.memo_enabled = memo
        self.state_low, self.state_high = np.array(state_low), np.array(state_high)
        self._actions = [self._grid(c) for c in range(len(self.model.contacts))]
        self._memo: dict[tuple, tuple[float, int, int]] = {}
        self.expansions = 0

    def _grid(self, contact: int) -> np.ndarray:
        lo, hi = self.model.action_low(contact), self.model.action_high(contact)
        axes = [
            np.linspace(lo[i], hi[i], n) if n > 1 else np.array([(lo[i] + hi[i]) / 2])
            for i, n in enumerate(self.points)
        ]
        return np.array(list(itertools.product(*axes)))

    def actions(self, contact: int) -> np.ndarray:
        """The discretised actions (dr, theta2, r2) of a contact, (A, 3)."""
        return self._actions[contact]

    def _key(self, state: np.ndarray, contact: int, impacts: int) -> tuple:
        frac = (state - self.state_low) / (self.state_high - self.state_low)
        cell = np.clip(np.rint(frac * (self.state_points - 1)), 0, self.state_points - 1)
        return (contact, impacts, *cell.astype(int).tolist())

    def _children(self, state: np.ndarray, contact: int):
        successors = np.flatnonzero(self.model.graph[contact])
        contacts = np.concatenate([np.full(len(self._actions[c]), c) for c in successors])
        index = np.concatenate([np.arange(len(self._actions[c])) for c in successors])
        actions = np.concatenate([self._actions[c] for c in successors])
        self.expansions += 1
        return contacts, index, self.model.phase(state[None], actions)

    def _value(
        self, state: np.ndarray, contact: int, impacts: int, root: bool = False
    ) -> tuple[float, int, int]:
        """(value, best next contact, index of its action) from a non-terminal state.

        `root`: expand this state itself rather than trust the memo of its grid cell, so
        the action returned is the best for this state (the cell's may not even be
        feasible here); its children still use the memo.
        """
        key = self._key(state, contact, impacts) if self.memo_enabled else None
        if key is not None and not root and key in self._memo:
            return self._memo[key]
        contacts, index, res = self._children(state, contact)
        reward = res.reward
        best = (-1.0, -1, -1)
        for i in np.argsort(-reward, kind="stable"):
            if reward[i] <= best[0]:
                break
            value = reward[i]
            if res.outcome[i] == IMPACT:
                nxt = FallState(*res.next_state[i], contact=int(contacts[i]), impacts=impacts + 1)
                if not self.model.terminal(nxt):
                    value = min(value, self._value(res.next_state[i], nxt.contact, impacts + 1)[0])
            if value > best[0]:
                best = (float(value), int(contacts[i]), int(index[i]))
        if key is not None and key not in self._memo:
            self._memo[key] = best
        return best

    def value(self, state: FallState) -> float:
        """The planner's estimate of the best achievable fall score from `state`."""
        self._memo.clear()
        return self._value(state.array(), state.contact, state.impacts)[0]

    def plan(self, state: FallState) -> FallPlan:
        """Plan from `state` and execute the plan on the model (so rewards are simulated).

        `planning_s` is the time of the first decision, the search from the initial state.
        """
        self._memo.clear()
        start = time.perf_counter()
        first = self._act(state)
        planning_s = time.perf_counter() - start
        decisions = iter([first])
        plan = run_fall(self.model, lambda s: next(decisions, None) or self._act(s), state)
        plan.planning_s = planning_s
        return plan

    def act(self, state: FallState) -> tuple[int, np.ndarray]:
        """The next contact and action from `state` (one planning query)."""
        self._memo.clear()
        return self._act(state)

    def action_values(
        self,
        state: FallState,
        actions: np.ndarray | None = None,
        contacts: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(contacts, actions, values): the fall score of making each contact with each
        action from `state` and planning the rest (one query). By default every contact the
        graph allows with every action of its grid; or the given (contacts, actions) rows."""
        self._memo.clear()
        if actions is None:
            contacts, _, res = self._children(state.array(), state.contact)
            actions = np.concatenate(
                [self._actions[c] for c in np.flatnonzero(self.model.graph[state.contact])]
            )
        else:
            actions, contacts = np.atleast_2d(actions), np.atleast_1d(contacts)
            res = self.model.phase(state.array()[None], actions)
        values = res.reward.copy()
        for i in np.flatnonzero(res.outcome == IMPACT):
            nxt = FallState(*res.next_state[i], contact=int(contacts[i]), impacts=state.impacts + 1)
            if not self.model.terminal(nxt):
                later = self._value(res.next_state[i], nxt.contact, nxt.impacts)[0]
                values[i] = min(values[i], later)
        return np.asarray(contacts), actions, values

    def _act(self, state: FallState) -> tuple[int, np.ndarray]:
        _, contact, i = self._value(state.array(), state.contact, state.impacts, root=True)
        return contact, self._actions[contact][i]

    @classmethod
    def on_grid(
        cls, grid: PlannerGrid, model: AbstractFallModel | None = None
    ) -> DynamicProgrammingPlanner:
        """The planner with the discretisation of a `PlannerGrid` setting."""
        return cls(model, grid.theta2_points, grid.r2_points, grid.dr_points, grid.state_points)
