"""Whole-body inverse dynamics for a floating-base robot on flat feet, as one quadratic
program per control step.

Unknowns x = [qacc (nv), wrench of each standing foot at its sole centre (6 each)]:

    equal      M[:6] qacc + h[:6] = sum_k J_k[:, :6]^T w_k      the floating base's dynamics
               J_k qacc + Jdot_k qvel = -d J_k qvel              a standing foot stays put
    inside     each foot's wrench: pushes (fz >= fz_min), within a friction pyramid, its
               centre of pressure on the sole, a small yaw moment
               every joint torque within its limit, tau = M[6:] qacc + h[6:] - sum J^T w
    least      the net centre of pressure at its target (the balance law's), the COM's
    squares    height, the pelvis and torso upright, the swing foot on its path, the
               standing posture, small wrenches

The soft tasks meet the physics where they conflict: the centre of pressure cannot leave
the soles and no joint exceeds its limit, so a COM acceleration the feet cannot give is
not asked of them. Solved with DAQP (a dense active-set QP solver).
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import mujoco
import numpy as np

EQUALITY = 5  # DAQP's sense flag of an equality row


@dataclass
class StanceFoot:
    """A foot on the ground: its body, the sole centre (world) where its wrench acts, its
    sole's half-length and half-width about that centre (m), and where its own centre of
    pressure should be (world)."""

    body: int
    point: np.ndarray
    half_length: float
    half_width: float
    pressure: np.ndarray


@dataclass
class SwingFoot:
    """A foot in the air: its body, a point on it now (world), and where that point should
    be, how fast and how accelerating (world); its sole is kept level, turned to `yaw`."""

    body: int
    point: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float


@dataclass
class WholeBodyWeights:
    """Weights of the soft tasks, gains of their feedback (per s^2 and per s) and the
    contact model's bounds."""

    net_pressure: float = 30.0
    foot_pressure: float = 0.3
    com: float = 10.0
    com_kp: float = 60.0
    com_kd: float = 15.0
    orientation: float = 5.0
    orientation_kp: float = 150.0
    orientation_kd: float = 25.0
    swing: float = 10.0
    swing_kp: float = 400.0
    swing_kd: float = 40.0
    posture: float = 0.05
    posture_kp: float = 100.0
    posture_kd: float = 20.0
    wrench: float = 1e-4
    regularisation: float = 1e-6
    foot_damping: float = 20.0  # per s: a standing foot's drift is damped out
    friction: float = 0.6  # the pyramid's slope, below the floor's friction
    torsion: float = 0.02  # m: yaw moment per N of normal force
    fz_min: float = 5.0  # N
    sole_margin: float = 0.01  # m kept between the centre of pressure and the sole's edge
    range_horizon: float = 0.05  # s ahead that joints are kept within their ranges


def orientation_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation vector taking `current` to `target` (3x3 rotations), world frame."""
    quat, err = np.zeros(4), np.zeros(3)
    mujoco.mju_mat2Quat(quat, (target @ current.T).reshape(-1))
    mujoco.mju_quat2Vel(err, quat, 1.0)
    return err


def yaw_rotation(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def moment_about(r: np.ndarray) -> np.ndarray:
    """3x6 map of a wrench (force, moment) at a point to its moment about a point `r` away
    from it: n + r x f."""
    cross = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    return np.hstack([cross, np.eye(3)])


class WholeBodyController:
    """Joint torques that balance the robot on its standing feet and move a swing foot.

    `joint_dofs` are the actuated dofs (qvel indices) in the order torques are returned,
    `joint_qpos` their qpos addresses, `posture` their standing angles and `limits` their
    torque limits (N m); `upright_bodies` are kept upright beside the root (a torso);
    `posture_scale` weighs each joint's posture task."""

    def __init__(
        self,
        model: mujoco.MjModel,
        root_body: int,
        joint_dofs: np.ndarray,
        joint_qpos: np.ndarray,
        posture: np.ndarray,
        limits: np.ndarray,
        weights: WholeBodyWeights | None = None,
        upright_bodies: tuple[int, ...] = (),
        posture_scale: np.ndarray | None = None,
    ):
        self.model = model
        self.root = root_body
        self.dofs = np.asarray(joint_dofs)
        self.qadr = np.asarray(joint_qpos)
        self.posture = np.asarray(posture, dtype=float)
        self.limits = np.asarray(limits, dtype=float)
        joints = model.dof_jntid[self.dofs]
        self.ranges = np.where(
            model.jnt_limited[joints][:, None].astype(bool),
            model.jnt_range[joints],
            np.array([-np.inf, np.inf]),
        )
        self.w = weights or WholeBodyWeights()
        self.upright_bodies = (root_body, *upright_bodies)
        n_joints = len(self.dofs)
        self.posture_scale = (
            np.ones(n_joints) if posture_scale is None else np.asarray(posture_scale, float)
        )
        nv = model.nv
        # Picks the actuated joints' entries out of a qvel-sized vector.
        self._select = np.zeros((n_joints, nv))
        self._select[np.arange(n_joints), self.dofs] = 1.0
        self._M = np.zeros((nv, nv))
        self._jacp, self._jacr = np.zeros((3, nv)), np.zeros((3, nv))
        self._jac_com = np.zeros((3, nv))
        self.wrenches = np.zeros((0, 6))  # of the last solve, world frame
        self.solved = True  # whether the last QP was solved (else torques were clipped)

    def _jacobian(self, data: mujoco.MjData, body: int, point: np.ndarray) -> np.ndarray:
        mujoco.mj_jac(self.model, data, self._jacp, self._jacr, point, body)
        return np.vstack([self._jacp, self._jacr])

    def _jacobian_dot(self, data: mujoco.MjData, body: int, point: np.ndarray) -> np.ndarray:
        mujoco.mj_jacDot(self.model, data, self._jacp, self._jacr, point, body)
        return np.vstack([self._jacp, self._jacr])

    def torques(
        self,
        data: mujoco.MjData,
        stance: list[StanceFoot],
        pressure: np.ndarray,
        com_acceleration: np.ndarray,
        com_height: float,
        yaw: float = 0.0,
        swing: SwingFoot | None = None,
    ) -> np.ndarray:
        """Joint torques (N m, in `joint_dofs` order) with the net centre of pressure at
        `pressure` (world point on the floor), the COM accelerating horizontally by
        `com_acceleration` (2) at height `com_height`, upright bodies facing `yaw`."""
        m, w = self.model, self.w
        nv, nc = m.nv, len(stance)
        n = nv + 6 * nc
        mujoco.mj_fullM(m, data, self._M)
        bias = data.qfrc_bias - data.qfrc_passive
        qvel = data.qvel
        jacs = [self._jacobian(data, f.body, f.point) for f in stance]

        def wrench_cols(k: int) -> slice:
            return slice(nv + 6 * k, nv + 6 * k + 6)

        # Joint torques as an affine map of x: tau = T x + bias.
        T = np.zeros((nv, n))
        T[:, :nv] = self._M
        for k, jac in enumerate(jacs):
            T[:, wrench_cols(k)] = -jac.T

        # Equalities: base dynamics, standing feet still.
        eq = [T[:6]]
        eq_rhs = [-bias[:6]]
        for foot, jac in zip(stance, jacs, strict=True):
            row = np.zeros((6, n))
            row[:, :nv] = jac
            jdot = self._jacobian_dot(data, foot.body, foot.point)
            eq.append(row)
            eq_rhs.append(-jdot @ qvel - w.foot_damping * (jac @ qvel))

        # Inequalities G x <= g: contact wrenches in each foot's frame, torque limits.
        G, g = [], []
        for k, foot in enumerate(stance):
            R = data.xmat[foot.body].reshape(3, 3)
            local = np.zeros((6, 6))
            local[:3, :3] = local[3:, 3:] = R.T
            length = foot.half_length - w.sole_margin
            width = foot.half_width - w.sole_margin
            mu, gamma = w.friction, w.torsion
            # rows over the local (fx, fy, fz, mx, my, mz)
            rows = np.array([
                [0, 0, -1, 0, 0, 0],
                [1, 0, -mu, 0, 0, 0], [-1, 0, -mu, 0, 0, 0],
                [0, 1, -mu, 0, 0, 0], [0, -1, -mu, 0, 0, 0],
                [0, 0, -length, 0, -1, 0], [0, 0, -length, 0, 1, 0],  # CoP x = -my / fz
                [0, 0, -width, 1, 0, 0], [0, 0, -width, -1, 0, 0],  # CoP y = mx / fz
                [0, 0, -gamma, 0, 0, 1], [0, 0, -gamma, 0, 0, -1],
            ], dtype=float)  # fmt: skip
            block = np.zeros((len(rows), n))
            block[:, wrench_cols(k)] = rows @ local
            G.append(block)
            g.append(np.r_[-w.fz_min, np.zeros(len(rows) - 1)])
        G.append(np.vstack([T[self.dofs], -T[self.dofs]]))
        g.append(np.r_[self.limits - bias[self.dofs], self.limits + bias[self.dofs]])
        # Joint ranges: no joint should pass its limit within `range_horizon` s,
        # q + h qdot + h^2 qacc / 2 within range (a joint already past it is only slowed).
        h = w.range_horizon
        q, dq = data.qpos[self.qadr], qvel[self.dofs]
        low, high = self.ranges[:, 0], self.ranges[:, 1]
        acc_high = np.maximum(2.0 * (high - q - h * dq) / h**2, -2.0 * dq / h)
        acc_low = np.minimum(2.0 * (low - q - h * dq) / h**2, -2.0 * dq / h)
        select = np.hstack([self._select, np.zeros((len(self.dofs), n - nv))])
        G.append(np.vstack([select, -select]))
        g.append(np.r_[acc_high, -acc_low])

        # Soft tasks.
        A, b = [], []

        def task(a: np.ndarray, target: np.ndarray, weight) -> None:
            root = np.sqrt(weight)
            A.append(root * a if np.ndim(root) == 0 else root[:, None] * a)
            b.append(root * target)

        def on_qacc(jac: np.ndarray) -> np.ndarray:
            return np.hstack([jac, np.zeros((jac.shape[0], n - nv))])

        net = np.zeros((2, n))
        for k, foot in enumerate(stance):
            net[:, wrench_cols(k)] = moment_about(foot.point - pressure)[:2]
            own = np.zeros((2, n))
            own[:, wrench_cols(k)] = moment_about(foot.point - foot.pressure)[:2]
            task(own, np.zeros(2), w.foot_pressure)
        if nc:
            task(net, np.zeros(2), w.net_pressure)
        mujoco.mj_jacSubtreeCom(m, data, self._jac_com, self.root)
        com = data.subtree_com[self.root]
        com_vel = self._jac_com @ qvel
        vertical = w.com_kp * (com_height - com[2]) - w.com_kd * com_vel[2]
        task(on_qacc(self._jac_com), np.r_[com_acceleration, vertical], w.com)
        upright = yaw_rotation(yaw)
        for body in self.upright_bodies:
            jac = self._jacobian(data, body, data.xpos[body])[3:]
            err = orientation_error(data.xmat[body].reshape(3, 3), upright)
            target = w.orientation_kp * err - w.orientation_kd * (jac @ qvel)
            task(on_qacc(jac), target, w.orientation)
        if swing is not None:
            jac = self._jacobian(data, swing.body, swing.point)
            vel = jac @ qvel
            linear = (
                swing.acceleration
                + w.swing_kp * (swing.position - swing.point)
                + w.swing_kd * (swing.velocity - vel[:3])
            )
            err = orientation_error(data.xmat[swing.body].reshape(3, 3), yaw_rotation(swing.yaw))
            angular = w.swing_kp * err - w.swing_kd * vel[3:]
            task(on_qacc(jac), np.r_[linear, angular], w.swing)
        q = data.qpos[self.qadr]
        target = w.posture_kp * (self.posture - q) - w.posture_kd * qvel[self.dofs]
        task(on_qacc(self._select), target, w.posture * self.posture_scale)
        if nc:
            task(np.hstack([np.zeros((6 * nc, nv)), np.eye(6 * nc)]), np.zeros(6 * nc), w.wrench)

        A_, b_ = np.vstack(A), np.concatenate(b)
        H = A_.T @ A_ + w.regularisation * np.eye(n)
        f = -A_.T @ b_
        C, d = np.vstack(eq), np.concatenate(eq_rhs)
        G_, g_ = np.vstack(G), np.concatenate(g)
        rows = np.vstack([C, G_])
        upper = np.concatenate([d, g_])
        lower = np.concatenate([d, np.full(len(g_), -1e30)])
        sense = np.r_[np.full(len(d), EQUALITY), np.zeros(len(g_))].astype(np.int32)
        x, _, exitflag, _ = daqp.solve(H, f, rows, upper, lower, sense)
        self.solved = exitflag == 1
        if not self.solved:
            # No torque within the limits keeps the feet still: the least-squares answer
            # to the equalities alone, clipped.
            kkt = np.block([[H, C.T], [C, np.zeros((len(d), len(d)))]])
            x = np.linalg.lstsq(kkt, np.r_[-f, d], rcond=None)[0][:n]
        self.wrenches = x[nv:].reshape(nc, 6)
        self.qacc = x[:nv]
        tau = (T @ x + bias)[self.dofs]
        return np.clip(tau, -self.limits, self.limits)
