"""Balance metrics: COM, its velocity, extrapolated COM and margin of stability."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import ConvexHull, QhullError


@dataclass(frozen=True)
class BalanceState:
    com: np.ndarray  # m, world
    com_velocity: np.ndarray  # m/s
    xcom: np.ndarray  # extrapolated COM (Hof 2005), horizontal, m
    margin: float  # signed distance of XcoM inside the support polygon, m (<0: outside)


def support_polygon(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Horizontal points of every contact with the floor (world body geoms), shape (k, 2)."""
    points = [
        data.contact[i].pos[:2].copy()
        for i in range(data.ncon)
        if model.geom_bodyid[data.contact[i].geom1] == 0
        or model.geom_bodyid[data.contact[i].geom2] == 0
    ]
    return np.array(points).reshape(-1, 2)


def margin_of_stability(point: np.ndarray, polygon_points: np.ndarray) -> float:
    """Signed distance of `point` to the convex hull of `polygon_points` (positive inside)."""
    if len(polygon_points) == 0:
        return -np.inf
    try:
        hull = ConvexHull(polygon_points)
    except (QhullError, ValueError):
        # Degenerate support (a point or a line): distance to it, counted as outside.
        return -float(np.min(np.linalg.norm(polygon_points - point, axis=1)))
    # Each facet: normal . x + offset <= 0 inside.
    distances = hull.equations[:, :2] @ point + hull.equations[:, 2]
    return float(-np.max(distances))


def balance_state(
    model: mujoco.MjModel, data: mujoco.MjData, root_body: int = 1, leg_length: float | None = None
) -> BalanceState:
    """COM state of the subtree at `root_body`; XcoM = COM + v / sqrt(g / l).

    Needs positions and velocities computed (after mj_step or mj_forward).

    `l` is the pendulum length: `leg_length` if given, else the COM height.
    """
    mujoco.mj_subtreeVel(model, data)
    com = data.subtree_com[root_body].copy()
    vel = data.subtree_linvel[root_body].copy()
    g = float(np.linalg.norm(model.opt.gravity))
    length = leg_length if leg_length is not None else max(com[2], 1e-6)
    xcom = com[:2] + vel[:2] / np.sqrt(g / length)
    return BalanceState(com, vel, xcom, margin_of_stability(xcom, support_polygon(model, data)))
