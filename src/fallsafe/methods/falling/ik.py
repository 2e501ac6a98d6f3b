"""Inverse kinematics from an abstract falling action to full-body joint targets.

The abstract action is geometry relative to the body: the leg (pivot contact to COM) of
length r1 + dr, and the stopper (COM to the next contact c2) of length r2 at angle theta2
from the leg. Both are unchanged when the whole body rotates in the sagittal plane, so they
are functions of the joint angles alone: we solve for the sagittal joints (hip, knee and
ankle pitch, shoulder pitch, elbow) that put them there, by damped least squares on MuJoCo's
analytic Jacobians (site and subtree-COM), from the current configuration. The PD servos
then track the solution.

Angles follow the abstract model: measured from vertical (+z), positive toward +x, in the
x-z plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

SAGITTAL_JOINTS = (
    "left_hip_pitch", "left_knee", "left_ankle_pitch",
    "right_hip_pitch", "right_knee", "right_ankle_pitch",
    "left_shoulder_pitch", "left_elbow", "right_shoulder_pitch", "right_elbow",
)  # fmt: skip


def sagittal_angle(v: np.ndarray) -> float:
    """Angle of a world vector's x-z projection from vertical, positive toward +x."""
    return float(np.arctan2(v[0], v[2]))


@dataclass
class IKResult:
    qpos: np.ndarray  # the solved configuration (root as given)
    targets: dict[str, float]  # joint name -> angle, for the servos
    error: float  # residual norm, m
    iterations: int


class StopperIK:
    """Solve joint angles for (leg length, stopper angle, stopper length)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        joints: tuple[str, ...] = SAGITTAL_JOINTS,
        damping: float = 0.005,
        max_iterations: int = 12,
        tolerance: float = 1e-3,
        patience: int = 3,
    ) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.joints = joints
        self.dofs = np.array([model.joint(j).dofadr[0] for j in joints])
        self.qadr = np.array([model.joint(j).qposadr[0] for j in joints])
        self.limits = np.array([model.jnt_range[model.joint(j).id] for j in joints])
        self.damping, self.max_iterations, self.tolerance = damping, max_iterations, tolerance
        self.patience = patience
        self._jac = np.zeros((3, model.nv))
        self._xz = np.array([0, 2])  # the sagittal plane's rows of world vectors
        self._damping_eye = damping**2 * np.eye(3)
        self._root = 1  # the floating base's body: its subtree COM is the robot's

    def _point(self, sites: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
        """Mean world position and sagittal Jacobian (x and z rows, the solved joints'
        columns) of some sites."""
        pos, jac = np.zeros(3), np.zeros((3, self.model.nv))
        for s in sites:
            mujoco.mj_jacSite(self.model, self.data, self._jac, None, s)
            pos += self.data.site_xpos[s]
            jac += self._jac
        return pos / len(sites), jac[self._xz][:, self.dofs] / len(sites)

    def geometry(
        self, qpos: np.ndarray, pivot_sites: tuple[int, ...], tip_sites: tuple[int, ...]
    ) -> tuple[float, float, float]:
        """(leg length, stopper angle from the leg, stopper length) of a configuration."""
        d = self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        com = d.subtree_com[self._root]
        pivot = np.mean([d.site_xpos[s] for s in pivot_sites], axis=0)
        tip = np.mean([d.site_xpos[s] for s in tip_sites], axis=0)
        a, b = (com - pivot)[[0, 2]], (tip - com)[[0, 2]]
        theta2 = sagittal_angle(np.array([b[0], 0, b[1]])) - sagittal_angle(
            np.array([a[0], 0, a[1]])
        )
        return float(np.hypot(*a)), float(np.angle(np.exp(1j * theta2))), float(np.hypot(*b))

    def solve(
        self,
        qpos: np.ndarray,
        pivot_sites: tuple[int, ...],
        tip_sites: tuple[int, ...],
        leg_length: float,
        theta2: float,
        r2: float,
    ) -> IKResult:
        """Damped least squares from `qpos`, until the residual is below `tolerance`, or
        `patience` steps in a row have not bettered the best (the target lies beyond the
        joints' reach: the steps then oscillate, so more of them only cost time), or after
        `max_iterations`; the best configuration met."""
        m, d = self.model, self.data
        q = qpos.copy()
        best_q, best_err, stalled = q.copy(), np.inf, 0
        iterations = 0
        for iterations in range(1, self.max_iterations + 1):  # noqa: B007
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            com = d.subtree_com[self._root]
            mujoco.mj_jacSubtreeCom(m, d, self._jac, self._root)
            j_com = self._jac[self._xz][:, self.dofs]
            pivot, j_pivot = self._point(pivot_sites)
            tip, j_tip = self._point(tip_sites)
            a, b = (com - pivot)[self._xz], (tip - com)[self._xz]
            length = math.hypot(a[0], a[1])
            phi = math.atan2(a[0], a[1])
            sin, cos = math.sin(phi + theta2), math.cos(phi + theta2)
            residual = np.array([b[0] - r2 * sin, b[1] - r2 * cos, length - leg_length])
            err = math.sqrt(residual @ residual)
            if err < best_err:
                best_q, best_err, stalled = q.copy(), err, 0
            else:
                stalled += 1
            if err < self.tolerance or stalled >= self.patience:
                break
            j_a = j_com - j_pivot
            j_phi = (a[1] * j_a[0] - a[0] * j_a[1]) / length**2
            jac = np.empty((3, len(self.dofs)))
            jac[:2] = j_tip - j_com
            jac[0] -= r2 * cos * j_phi
            jac[1] += r2 * sin * j_phi
            jac[2] = (a[0] * j_a[0] + a[1] * j_a[1]) / length
            step = jac.T @ np.linalg.solve(jac @ jac.T + self._damping_eye, residual)
            q[self.qadr] = np.clip(q[self.qadr] - step, self.limits[:, 0], self.limits[:, 1])
        targets = {j: float(best_q[a]) for j, a in zip(self.joints, self.qadr, strict=True)}
        return IKResult(qpos=best_q, targets=targets, error=best_err, iterations=iterations)
