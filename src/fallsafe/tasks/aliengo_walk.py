"""`fallsafe/AliengoWalk-v0`: the simulated Aliengo of the thesis's chapter 5 walking forward
at 0.8 m/s, the error-aware policy's comparison with 17 observable and 10 hidden parameters.

The robot (`fallsafe.bodies.quadruped.ALIENGO`, 20.6 kg, 44.4 N m servos) follows a
reference trot: diagonal leg pairs half a cycle apart, each foot x = A sin theta,
z = H max(0, cos theta) from its standing position (A = `amplitude`, default `STRIDE_M`;
H = `lift`, default `LIFT_M`; 2 Hz). Followed open-loop it carries the body at 0.65 m/s
in the nominal dynamics and 0.16-0.80 m/s at corners of the training ranges, so reaching the
target speed takes adapting to the dynamics. The policy's 12 actions are joint velocity
targets: each servo applies tau = kp (q_ref - q) + kd (qdot_ref + V a - qdot), where q_ref
and qdot_ref are the reference trot's joint angles and rates (analytic leg IK) and
V = `VELOCITY_TARGET` rad/s per unit of action; a = 0 follows the reference. Control at
20 Hz on 500 Hz physics.

State (39 numbers): gyro (3), roll, pitch, yaw (3), the torso's velocity in its own frame
(3), joint angles (12), joint velocities (12), feet in contact (4), sin and cos of the gait
phase (2). The thesis gives the state's size, not its contents; these are ours.

Reward, the thesis's tracking weights (k1 35, w1 0.75, k2 2, w2 0.2, w3 1.0):
w1 exp(-k1 (x_dot - 0.8)^2) + w2 exp(-k2 |omega|^2) + w3, the last paid for every step
the torso stays above `fall_height` (the episode ends when it does not); omega is the
torso's angular velocity. The thesis names the weights, not the terms; these are ours.

Parameters (`fallsafe.bodies.quadruped.ALIENGO_PARAMETERS`), training and testing ranges:

| parameter | mu/nu | nominal | train | test |
|---|---|---|---|---|
| kp_hip, kp_knee (N m/rad) | mu | 120 | 90-150 | 90-150 |
| kd (N m s/rad) | mu | 2.0 | 1.0-3.0 | 1.0-3.0 |
| torque_limit (N m) | mu | 44.4 | 35-50 | 35-50 |
| torso_mass (kg) | mu | 9.041 | 7.5-11.0 | 7.5-11.0 |
| <leg>_hip_mass (kg, 4) | mu | 1.993 | 1.6-2.4 | 1.6-2.4 |
| <leg>_thigh_mass (kg, 4) | mu | 0.639 | 0.5-0.8 | 0.5-0.8 |
| <leg>_calf_mass (kg, 4) | mu | 0.267 | 0.2-0.35 | 0.2-0.35 |
| abduction/hip/knee_damping (N m s/rad) | nu | 0.5 | 0.2-1.2 | 1.5-2.5 |
| abduction/hip/knee_friction (N m) | nu | 0 | 0-0.3 | 0.5-0.8 |
| contact_stiffness (1/s^2) | nu | 5000 | 2000-15000 | 300-1000 |
| contact_damping (1/s) | nu | 100 | 50-200 | 20-40 |
| friction | nu | 0.8 | 0.6-1.2 | 0.3-0.5 |
| sensor_delay (s) | nu | 0 | 0.02-0.03 | 0.035-0.05 |

Testing puts every hidden parameter outside its training range (softer, more slippery
ground, stiffer joints, longer delay), as the A1's tasks do.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fallsafe.bodies import quadruped
from fallsafe.sim.sensors import roll_pitch_yaw
from fallsafe.tasks.quadruped import QuadrupedTrot

STRIDE_M = 0.12  # m, the reference foot's forward and backward reach
LIFT_M = 0.08  # m, the reference foot's lift
VELOCITY_TARGET = 3.0  # rad/s of joint velocity target per unit of action
TARGET_SPEED = 0.8  # m/s
K1, W1, K2, W2, W3 = 35.0, 0.75, 2.0, 0.2, 1.0

_MASSES = {"hip": (1.6, 2.4), "thigh": (0.5, 0.8), "calf": (0.2, 0.35)}
TRAIN_RANGES: dict[str, tuple[float, float]] = {
    "kp_hip": (90.0, 150.0),
    "kp_knee": (90.0, 150.0),
    "kd": (1.0, 3.0),
    "torque_limit": (35.0, 50.0),
    "torso_mass": (7.5, 11.0),
    **{f"{leg}_{link}_mass": r for leg in quadruped.LEGS for link, r in _MASSES.items()},
    **{f"{joint}_damping": (0.2, 1.2) for joint in quadruped.JOINTS},
    **{f"{joint}_friction": (0.0, 0.3) for joint in quadruped.JOINTS},
    "contact_stiffness": (2000.0, 15000.0),
    "contact_damping": (50.0, 200.0),
    "friction": (0.6, 1.2),
    "sensor_delay": (0.02, 0.03),
}
TEST_RANGES: dict[str, tuple[float, float]] = {
    **TRAIN_RANGES,
    **{f"{joint}_damping": (1.5, 2.5) for joint in quadruped.JOINTS},
    **{f"{joint}_friction": (0.5, 0.8) for joint in quadruped.JOINTS},
    "contact_stiffness": (300.0, 1000.0),
    "contact_damping": (20.0, 40.0),
    "friction": (0.3, 0.5),
    "sensor_delay": (0.035, 0.05),
}


class AliengoWalk(QuadrupedTrot):
    """The Aliengo walking forward (+x) at `TARGET_SPEED` on joint velocity targets."""

    figures = quadruped.ALIENGO
    parameters = quadruped.ALIENGO_PARAMETERS
    train_ranges = TRAIN_RANGES
    test_ranges = TEST_RANGES
    stand_height = 0.365
    fall_height = 0.2
    state_size = 39

    def __init__(self, amplitude: float = STRIDE_M, lift: float = LIFT_M, **kwargs: Any):
        """`amplitude`: the reference foot's forward and backward reach (m); `lift`: its
        lift (m); other arguments as `QuadrupedTrot`'s."""
        self.lift = float(lift)
        super().__init__(amplitude=amplitude, **kwargs)

    def _bind(self) -> None:
        super()._bind()
        self._dofs = np.array([self.model.jnt_dofadr[self.model.joint(n).id]
                               for n in quadruped.joint_names()])  # fmt: skip
        self._torso = self.model.body("torso").id

    def reference_feet(self, time: float) -> np.ndarray:
        theta = self._thetas(time)
        out = np.zeros((4, 3))
        out[:, 0] = self.amplitude * np.sin(theta)
        out[:, 2] = self.lift * np.maximum(0.0, np.cos(theta))
        return out

    def gait_figures(self) -> tuple[float, ...]:
        return (self.amplitude, self.lift)

    def set_control(self, action: np.ndarray) -> None:
        self._action = np.clip(action, -1.0, 1.0)
        t, h = self.data.time + 0.5 * self.dt, 0.005
        q_ref = self.reference_joints(t)
        qdot_ref = (self.reference_joints(t + h) - self.reference_joints(t - h)) / (2 * h)
        # The servos' law is kp (ctrl - q) - kd qdot: this ctrl makes it
        # kp (q_ref - q) + kd (qdot_ref + V a - qdot).
        m = self.model
        kp = m.actuator_gainprm[self._servos, 0]
        kd = -m.actuator_biasprm[self._servos, 2]
        velocity = qdot_ref + VELOCITY_TARGET * self._action
        self.data.ctrl[self._servos] = q_ref + kd / kp * velocity

    def observe(self) -> np.ndarray:
        d = self.data
        rotation = d.xmat[self._torso].reshape(3, 3)
        phase = 2 * np.pi * self.phase()
        return np.concatenate(
            [
                d.sensordata[self._gyro : self._gyro + 3],
                roll_pitch_yaw(d.qpos[3:7]),
                rotation.T @ d.qvel[0:3],
                d.qpos[self._qadr],
                d.qvel[self._dofs],
                self.feet_in_contact(),
                [np.sin(phase), np.cos(phase)],
            ]
        )

    def reward(self) -> float:
        speed = float(self.data.qvel[0])
        spin = float(self.data.qvel[3:6] @ self.data.qvel[3:6])
        upright = self.fall_time is None
        tracking = W1 * float(np.exp(-K1 * (speed - TARGET_SPEED) ** 2))
        return tracking + W2 * float(np.exp(-K2 * spin)) + W3 * upright
