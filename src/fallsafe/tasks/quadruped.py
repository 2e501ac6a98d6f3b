"""The quadruped's tasks of the thesis's chapter 5: trotting in place and walking forward.

Both follow a reference trot: diagonal leg pairs (FR with RL, FL with RR) half a cycle
apart, each foot's position relative to its standing position a function of the gait
phase. The policy adds a residual to every foot's reference position (12 numbers in
[-1, 1], times `RESIDUAL_M`), and analytic leg IK turns the feet into the servos' joint
targets. Control at 20 Hz on 500 Hz physics.

- `fallsafe/QuadrupedInPlace-v0`: feet z = A max(0, sin theta), theta = 2 pi f t + the
  leg's phase; reward 0.5 exp(-20 |q - q_ref|) + 0.5 exp(-10 |c_dot|) - 1e-3 |a|^2.
- `fallsafe/QuadrupedWalk-v0`: feet x = A sin theta, z = A max(0, cos theta); reward
  0.5 exp(-20 |q - q_ref|) + 0.6 exp(-10 |yaw|) + min(x_dot, 0.6) - 1e-3 |a|^2.

q are the 12 joint angles and q_ref the IK of the reference feet (|q - q_ref| their mean
absolute difference, rad), c_dot the centre of mass's velocity, x_dot the torso's forward
speed. The walking reference lifts a foot while it moves forward (the thesis writes
z = A sin(theta - pi/2), whose sign depends on its x axis). The state (23 numbers): gyro
(3), roll, pitch, yaw (3), joint angles (12), feet in contact (4), gait phase in [0, 1).
The sensing delay (`sensor_delay`, s) is sampled within the control step, so 25 ms is
25 ms, not a whole 50 ms step.

For zero-shot transfer (`fallsafe.methods.transfer`) the tasks draw parameters from
`TRAIN_RANGES` and `TEST_RANGES` (observable mu: servo gains and masses; hidden nu: joint
damping, the ground's softness and friction, sensing delay; testing puts the hidden ones
outside training: softer, more slippery ground, stiffer joints, longer delay), and
`observed=[names]` appends those parameters, normalised to [-1, 1] over their training
range, to the observation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np
from gymnasium.spaces import Box

from fallsafe.bodies import quadruped
from fallsafe.control.leg_ik import Leg
from fallsafe.params import Parameter, ParameterSpace
from fallsafe.sim.sensors import roll_pitch_yaw
from fallsafe.tasks.base import PushableEnv

CONTROL_HZ = 20.0
RESIDUAL_M = 0.05  # m, the largest residual a policy adds to a foot's reference
EPISODE_SECONDS = 10.0
#: gait phase offsets of the legs, in `quadruped.LEGS` order (FR, FL, RR, RL)
TROT_PHASE = (0.0, np.pi, np.pi, 0.0)

#: training ranges of the transfer experiments (within the stand-in robot's draws)
TRAIN_RANGES: dict[str, tuple[float, float]] = {
    "kp": (40.0, 90.0),
    "kd": (1.0, 3.5),
    "torso_mass": (4.0, 6.5),
    "thigh_mass": (0.8, 1.3),
    "calf_mass": (0.15, 0.35),
    "damping": (0.2, 1.2),
    "contact_stiffness": (2000.0, 15000.0),
    "contact_damping": (50.0, 200.0),
    "friction": (0.6, 1.2),
    "sensor_delay": (0.02, 0.03),
}
#: testing ranges: observable ones as in training, hidden ones outside it
TEST_RANGES: dict[str, tuple[float, float]] = {
    **TRAIN_RANGES,
    "damping": (1.5, 2.5),
    "contact_stiffness": (300.0, 1000.0),
    "contact_damping": (20.0, 40.0),
    "friction": (0.3, 0.5),
    "sensor_delay": (0.035, 0.05),
}


class QuadrupedTrot(PushableEnv):
    """The quadruped following a reference trot (a subclass gives the feet's reference
    and the reward)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    push_body = "torso"
    feet = tuple(f"{leg}_calf" for leg in quadruped.LEGS)
    episode_seconds = EPISODE_SECONDS
    state_size = 23  # numbers `observe` returns
    #: the robot, its parameters and their transfer ranges
    figures: quadruped.QuadrupedFigures = quadruped.A1
    parameters: tuple[Parameter, ...] = quadruped.PARAMETERS
    train_ranges: Mapping[str, tuple[float, float]] = TRAIN_RANGES
    test_ranges: Mapping[str, tuple[float, float]] = TEST_RANGES
    stand_height = 0.283  # m, the torso's height standing on the soft ground at rest
    fall_height = 0.14  # m, the torso's height below which the episode ends

    def __init__(
        self,
        params: Mapping[str, float] | None = None,
        amplitude: float = 0.05,
        frequency: float = 2.0,
        init_noise: float = 0.01,
        render_mode: str | None = None,
        observed: Sequence[str] | None = None,
        told: Mapping[str, float] | None = None,
        elliptic_cones: bool = False,
        floor_solimp: Sequence[float] | None = None,
    ):
        """`observed`: parameters appended to the observation (normalised over their
        training range), for policies that are given them. `told`: the values given for
        them when they differ from the simulated ones (a robot's identified values, which
        an unknown load on it changes). `elliptic_cones` and `floor_solimp` set another
        contact model (MuJoCo's elliptic friction cones, the floor's constraint impedance),
        for a robot that is not the model."""
        self.told = dict(told or {})
        self.elliptic_cones = bool(elliptic_cones)
        self.floor_solimp = None if floor_solimp is None else [float(v) for v in floor_solimp]
        self.amplitude = float(amplitude)
        self.frequency = float(frequency)
        f = self.figures
        # the four legs, solved in one call (they differ only in their side)
        sides = np.array([quadruped.leg_side(leg) for leg in quadruped.LEGS])
        self._legs = Leg(f.thigh_offset, f.thigh_length, f.calf_length, sides)
        self._stand_feet = self._legs.forward(quadruped.stand_pose().reshape(4, 3))
        self._reference_joints: dict[tuple, np.ndarray] = {}
        frame_skip = round(1.0 / (CONTROL_HZ * quadruped.TIMESTEP))
        self.space = self.parameter_space()
        self._observed = [self.space.get(n).name for n in observed or []]
        termination = f"height:torso:{self.fall_height}"
        super().__init__(frame_skip, termination, params, init_noise, render_mode)
        self.action_space = Box(-1.0, 1.0, (12,), dtype=np.float32)
        size = self.state_size + len(self._observed)
        self.observation_space = Box(-np.inf, np.inf, (size,), dtype=np.float32)
        self._action = np.zeros(12)

    @classmethod
    def parameter_space(cls) -> ParameterSpace:
        """The quadruped's parameters with their training and testing ranges."""
        return ParameterSpace(
            dict(cls.train_ranges), dict(cls.test_ranges), parameters=cls.parameters
        )

    def parameter(self, name: str) -> Parameter:
        return self.space.get(name)

    def restore_state(self, qpos: np.ndarray, qvel: np.ndarray, time: float = 0.0) -> np.ndarray:
        """Put the simulation in (qpos, qvel) at `time` (the gait's phase follows it) as at
        an episode's start and return the observation (the delayed sensor holds only this
        state's reading)."""
        self.data.qpos[:], self.data.qvel[:] = qpos, qvel
        self.data.time = time
        mujoco.mj_forward(self.model, self.data)
        self.fall_time = None
        self._last_time = float(self.data.time)
        self.sensor.reset()
        return self._observation()

    def set_params(self, values: Mapping[str, float]) -> None:
        super().set_params(values)
        given = self.space.complete({**values, **self.told})
        self._param_obs = self.space.normalise(given, self._observed)

    def _observation(self) -> np.ndarray:
        obs = super()._observation()
        if not self._observed:
            return obs
        return np.concatenate([obs, self._param_obs]).astype(self.observation_space.dtype)

    def build_model(self, build_params: Mapping[str, float]) -> mujoco.MjModel:
        model = quadruped.build(elliptic_cones=self.elliptic_cones, figures=self.figures)
        if self.floor_solimp is not None:
            model.geom_solimp[model.geom("floor").id] = self.floor_solimp
        return model

    def _bind(self) -> None:
        super()._bind()
        m = self.model
        names = quadruped.joint_names()
        self._qadr = np.array([m.joint(n).qposadr[0] for n in names])
        self._servos = np.array([m.actuator(f"{n}_servo").id for n in names])
        self._foot_geoms = np.array([m.geom(f"{leg}_foot").id for leg in quadruped.LEGS])
        # a geom's foot (0-3), or 4 for every other geom and for `ngeom` (no geom)
        self._foot_slot = np.full(m.ngeom + 1, 4)
        self._foot_slot[self._foot_geoms] = np.arange(4)
        self._floor = m.geom("floor").id
        self._gyro = m.sensor("gyro").adr[0]

    def initial_qpos(self) -> np.ndarray:
        qpos = self.model.qpos0.copy()
        qpos[2] = self.stand_height
        qpos[self._qadr] = quadruped.stand_pose()
        return qpos

    # --- the reference gait ---------------------------------------------------------------
    def phase(self, time: float | None = None) -> float:
        """The gait phase in [0, 1) at `time` (now by default)."""
        t = self.data.time if time is None else time
        return float((t * self.frequency) % 1.0)

    def reference_feet(self, time: float) -> np.ndarray:
        """Each foot's reference offset from its standing position (4, 3), m: a function of
        the gait's phase alone."""
        raise NotImplementedError

    def reference_joints(self, time: float | None = None) -> np.ndarray:
        """q_ref: the 12 joint angles that put the feet at their reference (read-only)."""
        t = self.data.time if time is None else time
        # The gait repeats every cycle, and a step asks at a few phases only: each phase
        # (to a billionth of a cycle) is solved once, at that phase, for these figures.
        phase = round(t * self.frequency * 1e9) % 1_000_000_000
        key = (phase, *self.gait_figures())
        q_ref = self._reference_joints.get(key)
        if q_ref is None:
            feet = self._stand_feet + self.reference_feet(phase / (1e9 * self.frequency))
            q_ref = self._legs.inverse(feet).reshape(12)
            q_ref.flags.writeable = False
            if len(self._reference_joints) > 100_000:  # restored at many times
                self._reference_joints.clear()
            self._reference_joints[key] = q_ref
        return q_ref

    def gait_figures(self) -> tuple[float, ...]:
        """What the reference feet depend on besides the phase."""
        return (self.amplitude,)

    def _thetas(self, time: float) -> np.ndarray:
        return 2 * np.pi * self.frequency * time + np.asarray(TROT_PHASE)

    # --- acting and sensing ---------------------------------------------------------------
    def set_control(self, action: np.ndarray) -> None:
        self._action = np.clip(action, -1.0, 1.0)
        # Aim at the reference of the middle of the coming control step.
        t = self.data.time + 0.5 * self.dt
        feet = self._stand_feet + self.reference_feet(t) + RESIDUAL_M * self._action.reshape(4, 3)
        self.data.ctrl[self._servos] = self._legs.inverse(feet).reshape(12)

    def advance(self, nstep: int) -> None:
        # Take the reading the delayed sensor will return inside this control step.
        lag = min(nstep - 1, int(round(self.sensor.delay / self.model.opt.timestep)))
        if lag > 0:
            super().advance(nstep - lag)
            self.sensor.observe(self.data.time, self.observe())
            super().advance(lag)
        else:
            super().advance(nstep)

    def feet_in_contact(self) -> np.ndarray:
        """1 for each foot (FR, FL, RR, RL) touching the floor, else 0."""
        pairs = self.data.contact.geom
        on_floor = pairs == self._floor
        # each contact's geom other than the floor (ngeom where neither is the floor)
        other = np.where(
            on_floor[:, 0], pairs[:, 1], np.where(on_floor[:, 1], pairs[:, 0], self.model.ngeom)
        )
        touching = np.zeros(5)  # the fifth: contacts that are no foot's
        touching[self._foot_slot[other]] = 1.0
        return touching[:4]

    def observe(self) -> np.ndarray:
        d = self.data
        return np.concatenate(
            [
                d.sensordata[self._gyro : self._gyro + 3],
                roll_pitch_yaw(d.qpos[3:7]),
                d.qpos[self._qadr],
                self.feet_in_contact(),
                [self.phase()],
            ]
        )

    def tracking(self) -> float:
        """exp(-20 |q - q_ref|), |.| the mean absolute error over the 12 joints: how
        closely the joints follow the reference gait. (Over the 12 joints' norm instead,
        the servos' lag and sag alone score about 0.004, and no policy earns this term.)"""
        error = np.abs(self.data.qpos[self._qadr] - self.reference_joints()).mean()
        return float(np.exp(-20.0 * error))

    def _info(self) -> dict[str, Any]:
        return {**super()._info(), "x": float(self.data.qpos[0]), "tracking": self.tracking()}


class QuadrupedInPlace(QuadrupedTrot):
    """Trotting in place: feet lift and land where they stand; the body keeps still."""

    def reference_feet(self, time: float) -> np.ndarray:
        out = np.zeros((4, 3))
        out[:, 2] = self.amplitude * np.maximum(0.0, np.sin(self._thetas(time)))
        return out

    def reward(self) -> float:
        com_speed = np.linalg.norm(self.data.subtree_linvel[self.model.body("torso").id])
        effort = 1e-3 * float(self._action @ self._action)
        return 0.5 * self.tracking() + 0.5 * float(np.exp(-10.0 * com_speed)) - effort


class QuadrupedWalk(QuadrupedTrot):
    """Walking forward (+x) on a trot whose feet swing forward while lifted."""

    def reference_feet(self, time: float) -> np.ndarray:
        theta = self._thetas(time)
        out = np.zeros((4, 3))
        out[:, 0] = self.amplitude * np.sin(theta)
        out[:, 2] = self.amplitude * np.maximum(0.0, np.cos(theta))
        return out

    def reward(self) -> float:
        yaw = abs(roll_pitch_yaw(self.data.qpos[3:7])[2])
        forward = min(float(self.data.qvel[0]), 0.6)
        effort = 1e-3 * float(self._action @ self._action)
        return 0.5 * self.tracking() + 0.6 * float(np.exp(-10.0 * yaw)) + forward - effort
