"""LQR balance on the linearised inverted pendulum: the ankle and hip strategies.

The standing humanoid is a 3D inverted pendulum pivoting at the ankles: mass m, COM height
l above them, inertia I about each horizontal axis. Tilt angles from upright in the sagittal
(pitch, about +y) and frontal (roll, about +x) planes, linearised:

    I theta'' = m g l theta + u          (each plane)

State x = (theta_pitch, theta_roll, theta_pitch', theta_roll'), input u = body torques
(pitch, roll); u = -K x with K from the continuous algebraic Riccati equation. The torque
goes first to the ankles (the ankle strategy), up to `ankle_limit`; the rest goes to the
hips (the hip strategy).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.linalg import solve_continuous_are

GRAVITY = 9.81


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """K = R^-1 B^T P, P solving A^T P + P A - P B R^-1 B^T P + Q = 0."""
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


@dataclass(frozen=True)
class InvertedPendulum:
    """The linear model of a standing body: mass (kg), COM height over the ankles (m),
    inertia about the ankle axis per plane (kg m^2)."""

    mass: float
    com_height: float
    inertia_pitch: float
    inertia_roll: float

    def linear_model(self) -> tuple[np.ndarray, np.ndarray]:
        mgl = self.mass * GRAVITY * self.com_height
        inertia = np.array([self.inertia_pitch, self.inertia_roll])
        A = np.zeros((4, 4))
        A[0, 2] = A[1, 3] = 1.0
        A[2, 0], A[3, 1] = mgl / inertia
        B = np.zeros((4, 2))
        B[2, 0], B[3, 1] = 1.0 / inertia
        return A, B

    @classmethod
    def of(
        cls, model: mujoco.MjModel, data: mujoco.MjData, root_body: int, pivot: np.ndarray
    ) -> InvertedPendulum:
        """Measure the pendulum of the subtree at `root_body` about `pivot` (world point)."""
        bodies = [b for b in range(model.nbody) if _in_subtree(model, b, root_body)]
        mass = float(model.body_mass[bodies].sum())
        com = data.subtree_com[root_body]
        inertia = np.zeros(2)
        for b in bodies:
            r = data.xipos[b] - pivot
            R = data.ximat[b].reshape(3, 3)
            world = R @ np.diag(model.body_inertia[b]) @ R.T
            m = model.body_mass[b]
            inertia[0] += world[1, 1] + m * (r[0] ** 2 + r[2] ** 2)  # about y
            inertia[1] += world[0, 0] + m * (r[1] ** 2 + r[2] ** 2)  # about x
        return cls(mass, float(com[2] - pivot[2]), float(inertia[0]), float(inertia[1]))


def _in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = model.body_parentid[body]
    return root == 0


def tilt_state(com_offset: np.ndarray, com_velocity: np.ndarray, height: float) -> np.ndarray:
    """Pendulum state from the COM's offset from the pivot and its velocity (world frame).

    A positive pitch moves the COM to +x; a positive roll (about +x) moves it to -y.
    """
    return np.array(
        [
            np.arctan2(com_offset[0], height),
            np.arctan2(-com_offset[1], height),
            com_velocity[0] / height,
            -com_velocity[1] / height,
        ]
    )


class LQRBalance:
    """Body torques u = -K x, split between ankles (up to the feet's limit) and hips."""

    def __init__(
        self,
        pendulum: InvertedPendulum,
        Q: np.ndarray | list[float] = (1000.0, 1000.0, 10.0, 10.0),
        R: np.ndarray | list[float] = (0.005, 0.005),
        ankle_limit: tuple[float, float] = (np.inf, np.inf),
    ):
        self.pendulum = pendulum
        self.Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
        self.R = np.diag(R) if np.ndim(R) == 1 else np.asarray(R)
        A, B = pendulum.linear_model()
        self.K = lqr_gain(A, B, self.Q, self.R)
        self.ankle_limit = np.asarray(ankle_limit, dtype=float)

    def body_torque(self, state: np.ndarray) -> np.ndarray:
        """(pitch, roll) torque the ground and hips must put on the body, N m."""
        return -self.K @ state

    def split(self, torque: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ankle, hip) shares of a body torque: the ankles first, the hips the rest."""
        ankle = np.clip(torque, -self.ankle_limit, self.ankle_limit)
        return ankle, torque - ankle
