"""The next node's initial distribution: the mean by gradient steps through a value net.

Minimise V_k(s) + w |(s - mu_rho) / scale|^2 subject to V_k(s) >= tau_k and the task's
constraints, by feasible descent: from the parent's mean, step along the objective's
gradient (through the value network; at most `lr` long in normalised units), project onto
the constraints, and halve the step until the new point keeps V_k >= tau_k and lowers the
objective; stop when no step does.
Lower value pulls toward states the parent barely handles, the distance term toward the
task's own start. `scale` (the state box's extent) makes the distance unit-free; both
terms are divided by their size at the start, so w weighs them alike on any task.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch


def next_node_mean(
    value: Callable[[torch.Tensor], torch.Tensor],
    start: np.ndarray,
    target: np.ndarray,
    threshold: float,
    project: Callable[[np.ndarray], np.ndarray],
    scale: np.ndarray,
    w: float = 1.0,
    steps: int = 200,
    lr: float = 0.05,
) -> tuple[np.ndarray, float]:
    """(the new mean, V there). `value` maps a batch of states (n, d) to V (n,). A start
    outside the good zone climbs V first; if it cannot reach the zone, the point it got
    to is returned with its (low) value."""
    scale = np.asarray(scale, dtype=float)
    s = np.asarray(project(np.asarray(start, dtype=float)), dtype=float)

    def v_of(x: np.ndarray) -> float:
        with torch.no_grad():
            return float(value(torch.as_tensor(x[None], dtype=torch.float32))[0])

    v = v_of(s)
    v_scale = max(abs(v), abs(threshold), 1e-6)
    d_scale = max(float((((s - target) / scale) ** 2).sum()), 1e-6)

    def objective(x: np.ndarray, vx: float) -> float:
        return vx / v_scale + w * float((((x - target) / scale) ** 2).sum()) / d_scale

    # A mean below its own threshold (the tree's split can sit above the mean's value)
    # first climbs V into the good zone.
    for _ in range(steps):
        if v >= threshold:
            break
        x = torch.as_tensor(s[None], dtype=torch.float32).requires_grad_(True)
        value(x)[0].backward()
        direction = _unit_step(x.grad[0].numpy(), scale)
        step = lr
        while step > 1e-4:
            candidate = np.asarray(project(s + step * direction), dtype=float)
            v_new = v_of(candidate)
            if v_new > v:
                s, v = candidate, v_new
                break
            step /= 2
        else:
            break
    if v < threshold:
        return s, v
    current = objective(s, v)
    for _ in range(steps):
        x = torch.as_tensor(s[None], dtype=torch.float32).requires_grad_(True)
        distance = (((x[0] - torch.as_tensor(target)) / torch.as_tensor(scale)) ** 2).sum()
        loss = value(x)[0] / v_scale + w * distance / d_scale
        loss.backward()
        direction = _unit_step(x.grad[0].numpy(), scale)
        step = lr
        while step > 1e-4:
            candidate = np.asarray(project(s - step * direction), dtype=float)
            v_new = v_of(candidate)
            if v_new >= threshold and objective(candidate, v_new) < current:
                s, v, current = candidate, v_new, objective(candidate, v_new)
                break
            step /= 2
        else:
            break
    return s, v


def _unit_step(gradient: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The gradient's direction in normalised coordinates (s / scale), as a step of unit
    normalised length in the box's units. Steps are then `lr` long at most and halve
    to 1e-4: with the raw gradient, whose size grows as the mean nears the task's start
    (the distance term is divided by its size at the start), the smallest step still
    jumped out of the good zone and discovery stopped where it began (a hopper chain
    stalled at 0.19 from the lying start, V far above the threshold)."""
    g = gradient * scale
    norm = float(np.linalg.norm(g))
    return g / norm * scale if norm > 0 else np.zeros_like(g)
