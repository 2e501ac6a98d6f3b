"""fallsafe/ComanBalance-v0: push recovery of the standing COMAN-like humanoid with a
model-based balance controller and a learned residual (thesis 3.2).

Torque at every joint (the thesis's torque equation in 3.2):

    tau = PD(q_target - q)   toward the standing pose, shoulders offset by the policy
        + tau_model          the LQR's ankle and hip torques (model_based="lqr" or "stepping")
        + tau_policy         the policy's offsets at the hips and ankles

Action (12 in [-1, 1], `ACTION_NAMES`): hip and ankle torque offsets, pitch and roll,
left and right (times `torque_scale` N m), then shoulder pitch and roll target offsets
(times `target_scale` rad). Observation: COM minus centre of support (3, times 20 per m),
COM velocity (3, times 2 per m/s), joint angles (23, rad).
Reward: alive bonus - w_p |C - C_target|^2 - w_d |Cdot|^2; the thesis's reward (no
bonus) is in info["thesis_reward"]. Each episode's push, on the torso for `push_duration`
s, comes from `push_sampler` (fallsafe.learn.push_sampling) unless reset() is given pushes.
Success: the COM still above the fall height at the episode's end.

With model_based="stepping" the LQR balances until the capture point comes within
`takeover_margin` m of the feet's edge; from then on, for the rest of the episode, a
whole-body controller (fallsafe.control.whole_body: inverse dynamics as a quadratic
program with the soles' contact and the joints' torque limits as constraints) drives every
joint. It holds the centre of pressure where the capture-point law puts it,

    p = clip(xi + k (xi - centre of support)),  inside the standing feet,

and once the capture point has left the feet by `step_trigger` m the capture-point
stepper (fallsafe.control.stepping) swings a foot to where the capture point will be; the
landing point follows the capture point during the first part of the swing, and the swing
ends when the foot takes weight. The servos then hold no force (their target follows the
joint), so the motors carry the whole-body torques plus the residual.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import mujoco
import numpy as np

from fallsafe.bodies import coman
from fallsafe.control.lqr import InvertedPendulum, LQRBalance, tilt_state
from fallsafe.control.stepping import GRAVITY, CapturePointStepper, capture_point
from fallsafe.control.whole_body import (
    StanceFoot,
    SwingFoot,
    WholeBodyController,
    WholeBodyWeights,
)
from fallsafe.errors import FallsafeError
from fallsafe.sim.contact import floor_contacts
from fallsafe.sim.push import Push
from fallsafe.tasks.coman_stand import ComanStand, _box

TORQUE_JOINTS = (
    "left_hip_pitch",
    "right_hip_pitch",
    "left_hip_roll",
    "right_hip_roll",
    "left_ankle_pitch",
    "right_ankle_pitch",
    "left_ankle_roll",
    "right_ankle_roll",
)
TARGET_JOINTS = (
    "left_shoulder_pitch",
    "right_shoulder_pitch",
    "left_shoulder_roll",
    "right_shoulder_roll",
)
ACTION_NAMES = TORQUE_JOINTS + TARGET_JOINTS
OBS_SCALE = (20.0, 2.0)  # per m of COM offset, per m/s of COM velocity
SIDES = ("left", "right")  # the stepper's foot 0 is the left foot
# How the whole-body controller steps and balances (measured on the stepping protocol).
STEPPER = {"max_width": 0.3, "pressure_reach": 0.7, "adjust_until": 0.7}
WHOLE_BODY = WholeBodyWeights(swing=100.0)
PRESSURE_GAIN = 1.0  # k of the capture-point law
PRESSURE_MARGIN = 0.03  # m: each foot's own centre-of-pressure target stays this far inside
ARM_POSTURE = 100.0  # weight of the arms' posture against the legs' and waist's
MAX_CROUCH = 0.03  # m the COM may be lowered for the standing legs to reach their feet
TOUCH_DOWN = (0.6, 30.0)  # a swing ends once past this share of it, at this load (N)


class ComanBalance(ComanStand):
    def __init__(
        self,
        model_based: Literal["lqr", "stepping", "none"] = "lqr",
        Q: Sequence[float] = (1000.0, 1000.0, 10.0, 10.0),
        R: Sequence[float] = (0.005, 0.005),
        push_sampler: Any = None,
        push_onset: float = 0.5,
        push_duration: float = 0.2,
        episode_seconds: float = 3.0,
        torque_scale: float = 35.0,
        target_scale: float = 0.5,
        alive_bonus: float = 1.0,
        w_p: float = 1.0,
        w_d: float = 0.1,
        fall: str = "height:com:0.3",
        step_trigger: float = 0.0,
        takeover_margin: float = 0.05,
        **kwargs: Any,
    ):
        if model_based not in ("lqr", "stepping", "none"):
            raise FallsafeError(
                f"model_based '{model_based}': expected 'lqr', 'stepping' or 'none'"
            )
        if step_trigger < 0:
            raise FallsafeError(
                f"step_trigger {step_trigger} m: expected >= 0 (how far the capture point "
                "leaves the feet before a step)"
            )
        if takeover_margin < 0:
            raise FallsafeError(
                f"takeover_margin {takeover_margin} m: expected >= 0 (how near the feet's "
                "edge the capture point comes before the whole-body controller takes over)"
            )
        self.model_based = model_based
        # used with model_based="stepping" only
        self.step_trigger, self.takeover_margin = step_trigger, takeover_margin
        self.Q, self.R = tuple(Q), tuple(R)
        self.push_sampler = push_sampler
        self.push_onset, self.push_duration = push_onset, push_duration
        self.episode_seconds = episode_seconds
        self.torque_scale, self.target_scale = torque_scale, target_scale
        self.alive_bonus = alive_bonus
        self._sampled_direction: float | None = None
        super().__init__(actuation="pd", fall=fall, w_p=w_p, w_d=w_d, **kwargs)
        self.action_space = _box(-1.0, 1.0, len(ACTION_NAMES))
        n = len(coman.JOINTS)
        self.layout = {"com": slice(0, 3), "com_vel": slice(3, 6), "joint_pos": slice(6, 6 + n)}
        self.observation_space = _box(-np.inf, np.inf, 6 + n)

    @property
    def action_names(self) -> tuple[str, ...]:
        return ACTION_NAMES

    def default_controller(self):
        """Zero residual: the task's own LQR (and stepper) balance the robot."""
        from fallsafe.control import ZeroController

        return ZeroController(self.action_space.shape[0])

    def _bind(self) -> None:
        super()._bind()
        m, d = self.model, mujoco.MjData(self.model)
        d.qpos[:] = self._stand
        mujoco.mj_forward(m, d)
        # The pendulum, and the COM's place over the feet that balance returns it to.
        self._ankles = [m.body(f"{side}_ankle_roll_link").id for side in ("left", "right")]
        pivot = d.xpos[self._ankles].mean(axis=0)
        self.pendulum = InvertedPendulum.of(m, d, self._pelvis, pivot)
        feet = d.site_xpos[self._foot_sites].sum(axis=0) * 0.25
        self.com_target = d.subtree_com[self._pelvis] - feet
        joint = {name: i for i, name in enumerate(coman.JOINTS)}
        # The ankles take what their two motors can give; the hips the rest. Capping the
        # ankles at the sole's centre-of-pressure limit instead (m g x 7 cm) measured worse:
        # 20 N backward and 36 N forward against 36 and 76 (Q = diag(1000, 1000, 10, 10)).
        ankle_max = 2 * self._torque_limit[joint["left_ankle_pitch"]]
        self.lqr = LQRBalance(self.pendulum, self.Q, self.R, ankle_limit=(ankle_max, ankle_max))
        self._torque_dofs = np.array([joint[j] for j in TORQUE_JOINTS])
        self._target_dofs = np.array([joint[j] for j in TARGET_JOINTS])
        self._ankle_pitch = [joint["left_ankle_pitch"], joint["right_ankle_pitch"]]
        self._ankle_roll = [joint["left_ankle_roll"], joint["right_ankle_roll"]]
        self._hip_pitch = [joint["left_hip_pitch"], joint["right_hip_pitch"]]
        self._hip_roll = [joint["left_hip_roll"], joint["right_hip_roll"]]
        self.stepper = None
        if self.model_based == "stepping":
            self.stepper = CapturePointStepper(
                self.pendulum.com_height, trigger_margin=self.step_trigger, **STEPPER
            )
            joints = list(coman.JOINTS)
            arms = [("shoulder" in j or "elbow" in j) for j in joints]
            self.whole_body = WholeBodyController(
                m, self._pelvis, self._vadr, self._qadr, self._stand_targets,
                self._torque_limit, WHOLE_BODY,
                upright_bodies=(m.body(coman.TORSO).id,),
                posture_scale=np.where(arms, ARM_POSTURE, 1.0),
            )  # fmt: skip
        self._feet_bodies = [m.body(f"{side}_foot").id for side in SIDES]
        self._hips = [m.body(f"{side}_thigh_upper").id for side in SIDES]
        self._hip_height = float(d.xpos[self._hips[0], 2])
        self._length_scale = (self._build_params or {}).get("length_scale", 1.0)
        self._com_height = float(d.subtree_com[self._pelvis, 2])
        self._floor = m.geom_bodyid == 0
        self._whole_body_on = False

    # --- the torque equation ------------------------------------------------------------
    def model_torque(self) -> np.ndarray:
        """The model-based controller's joint torques (23, in JOINTS order), N m: the LQR's,
        or the whole-body controller's once it has taken over."""
        tau = np.zeros(len(coman.JOINTS))
        if self.model_based == "none":
            return tau
        if self._whole_body_on:
            return self.whole_body_torque()
        d = self.data
        com = d.subtree_com[self._pelvis] - self.support_centre() - self.com_target
        state = tilt_state(com, d.subtree_linvel[self._pelvis], self.pendulum.com_height)
        ankle, hip = self.lqr.split(self.lqr.body_torque(state))
        # A joint pushes its child (the foot, the thigh) one way and the body above the
        # other: to put torque u on the body, each of the two joints gives -u / 2.
        tau[self._ankle_pitch] = -ankle[0] / 2
        tau[self._ankle_roll] = -ankle[1] / 2
        tau[self._hip_pitch] = -hip[0] / 2
        tau[self._hip_roll] = -hip[1] / 2
        return tau

    # --- stepping -----------------------------------------------------------------------
    def support_centre(self) -> np.ndarray:
        """Mean of the toe and heel points of the feet on the ground: both, or the stance
        foot's while the other swings (the LQR balances over it, the policy sees it)."""
        plan = self.stepper.plan if self.stepper is not None else None
        if plan is None:
            return super().support_centre()
        stance = self._foot_sites[2 * (1 - plan.side) : 2 * (1 - plan.side) + 2]
        return self.data.site_xpos[stance].mean(axis=0)

    def capture(self) -> np.ndarray:
        d = self.data
        com, vel = d.subtree_com[self._pelvis], d.subtree_linvel[self._pelvis]
        return capture_point(com[:2], vel[:2], self.pendulum.com_height)

    def feet_loads(self) -> np.ndarray:
        """Normal force of the floor on the left and right foot, N."""
        loads = np.zeros(2)
        for body, _, normal in floor_contacts(self.model, self.data, self._floor):
            for k in (0, 1):
                if body == self._feet_bodies[k]:
                    loads[k] += normal
        return loads

    def update_steps(self) -> None:
        """Hand over to the whole-body controller once the capture point nears the feet's
        edge; then let the stepper start, adjust or end a step."""
        d = self.data
        sites = d.site_xpos[self._foot_sites]  # left toe, left heel, right toe, right heel
        xi = self.capture()
        if not self._whole_body_on:
            low, high = sites[:, :2].min(axis=0), sites[:, :2].max(axis=0)
            margin = self.takeover_margin
            self._whole_body_on = bool(np.any(xi < low + margin) or np.any(xi > high - margin))
            if not self._whole_body_on:
                return
        centres = np.array([sites[:2, :2].mean(axis=0), sites[2:, :2].mean(axis=0)])
        ankles = d.xpos[self._ankles]
        plan = self.stepper.plan
        if plan is not None and d.time - plan.start_time > TOUCH_DOWN[0] * self.stepper.swing_time:
            if self.feet_loads()[plan.side] > TOUCH_DOWN[1]:
                self.stepper.touch_down(d.time, ankles[plan.side])
        before = self.stepper.plan
        self.stepper.update(d.time, xi, centres, sites[:, :2], ankles)
        if self.stepper.plan is not None and self.stepper.plan is before:
            self.stepper.adjust(d.time, xi, centres, sites[:, :2], ankles)

    def whole_body_torque(self) -> np.ndarray:
        """The whole-body controller's torques: the centre of pressure by the capture-point
        law over the standing feet, the swing foot along the stepper's path."""
        d = self.data
        sites = d.site_xpos[self._foot_sites]
        centres = [sites[:2].mean(axis=0), sites[2:].mean(axis=0)]
        plan = self.stepper.plan
        swing = plan.side if plan is not None and d.time >= plan.start_time else None
        standing = [k for k in (0, 1) if k != swing]
        soles = np.vstack([sites[2 * k : 2 * k + 2, :2] for k in standing])
        inset = np.array([0.0, coman.FOOT_HALF_WIDTH - 0.01])
        low, high = soles.min(axis=0) - inset, soles.max(axis=0) + inset
        centre = np.mean([centres[k][:2] for k in standing], axis=0)
        xi = self.capture()
        pressure = np.clip(xi + PRESSURE_GAIN * (xi - centre), low, high)
        feet = []
        half_length = (coman.FOOT_X[1] - coman.FOOT_X[0]) / 2
        for k in standing:
            sole = sites[2 * k : 2 * k + 2, :2]
            own_low = sole.min(axis=0) + [PRESSURE_MARGIN, -coman.FOOT_HALF_WIDTH + 0.01]
            own_high = sole.max(axis=0) - [PRESSURE_MARGIN, -coman.FOOT_HALF_WIDTH + 0.01]
            own = np.array([*np.clip(pressure, own_low, own_high), centres[k][2]])
            feet.append(
                StanceFoot(self._feet_bodies[k], centres[k], half_length,
                           coman.FOOT_HALF_WIDTH, own)
            )  # fmt: skip
        floor = float(np.mean([centres[k][2] for k in standing]))
        omega2 = GRAVITY / self.pendulum.com_height
        com = d.subtree_com[self._pelvis]
        acceleration = omega2 * (com[:2] - pressure)
        # A standing leg stretched to a far foot cannot hold the hips at standing height.
        reach = 0.97 * (coman.THIGH + coman.SHIN) * self._length_scale
        crouch = 0.0
        for k in standing:
            flat = np.linalg.norm(d.xpos[self._hips[k], :2] - d.xpos[self._ankles[k], :2])
            allowed = d.xpos[self._ankles[k], 2] + np.sqrt(max(reach**2 - flat**2, 0.0))
            crouch = max(crouch, self._hip_height - allowed)
        height = self._com_height - min(crouch, MAX_CROUCH)
        target = None
        if swing is not None:
            step, t = self.stepper, d.time
            h = 0.01  # s: the path's velocity and acceleration by central differences
            ahead, now, behind = (step.swing_ankle(t + h), step.swing_ankle(t),
                                  step.swing_ankle(t - h))  # fmt: skip
            target = SwingFoot(
                self._feet_bodies[swing], d.xpos[self._ankles[swing]].copy(), now,
                (ahead - behind) / (2 * h), (ahead - 2 * now + behind) / h**2, 0.0,
            )  # fmt: skip
        return self.whole_body.torques(
            d, feet, np.array([*pressure, floor]), acceleration, height, 0.0, target
        )

    def compose(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(servo targets, motor torques) for an action, both in JOINTS order. With the
        stepper, this also advances it: call it once per control step."""
        a = np.clip(action, -1.0, 1.0)
        targets = self._stand_targets.copy()
        if self.stepper is not None:
            self.update_steps()
        if self._whole_body_on:
            # Servos that follow their joint hold no force: the motors carry the torques.
            d = self.data
            targets = d.qpos[self._qadr] + (coman.KD / coman.KP) * d.qvel[self._vadr]
        targets[self._target_dofs] += self.target_scale * a[len(TORQUE_JOINTS) :]
        torques = self.model_torque()
        torques[self._torque_dofs] += self.torque_scale * a[: len(TORQUE_JOINTS)]
        return targets, torques

    def set_control(self, action: np.ndarray) -> None:
        mujoco.mj_subtreeVel(self.model, self.data)
        targets, torques = self.compose(action)
        self.data.ctrl[self._servos] = targets
        self.data.ctrl[self._motors] = torques

    # --- episodes -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        obs, info = super().reset(seed=seed, options=options)
        self._sampled_direction = None
        if self.stepper is not None:
            self.stepper.reset()
        self._whole_body_on = False
        if "pushes" not in (options or {}) and self.push_sampler is not None:
            # Drawn from the episode's seeded generator; the push starts later (onset).
            direction, magnitude = self.push_sampler.sample(self.np_random)
            self._sampled_direction = direction
            self.set_pushes(
                [Push(coman.TORSO, direction, magnitude, self.push_duration, self.push_onset)]
            )
        return obs, info

    def end_episode(self, success: bool) -> None:
        if self._sampled_direction is not None:
            self.push_sampler.record(self._sampled_direction, success)
            self._sampled_direction = None

    def observe(self) -> np.ndarray:
        d = self.data
        mujoco.mj_subtreeVel(self.model, d)
        self._com = d.subtree_com[self._pelvis] - self.support_centre()
        self._com_vel = d.subtree_linvel[self._pelvis]
        # Scaled so each input is of order one: the policy learns from what it can see.
        return np.concatenate([self._com * OBS_SCALE[0], self._com_vel * OBS_SCALE[1], d.qpos[7:]])

    def thesis_reward(self) -> float:
        err = self._com - self.com_target
        return -self.w_p * float(err @ err) - self.w_d * float(self._com_vel @ self._com_vel)

    def reward(self) -> float:
        return self.alive_bonus + self.thesis_reward()

    def _info(self) -> dict[str, Any]:
        info = super()._info()
        if hasattr(self, "_com"):
            info["thesis_reward"] = self.thesis_reward()
        return info


def lqr_table_row(Q: Sequence[float], R: Sequence[float] = (0.005, 0.005)) -> dict[str, Any]:
    """The LQR gain of the COMAN-like humanoid's pendulum for one weighting."""
    env = ComanBalance(Q=Q, R=R)
    return {"Q": list(Q), "R": list(R), "K": env.lqr.K.tolist(), "pendulum": vars(env.pendulum)}
