"""Simulating a recording's commands on a model, many parameter sets at once.

`RobotModel` holds a legged robot's two nominal models (suspended in the air and standing
on the ground) and makes copies with parameter values applied. `simulate` replays a
recording's commands on one model per trajectory with `mujoco.rollout` (C loops on a
thread pool) and returns the states as the recording lays them out.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from fallsafe.errors import FallsafeError
from fallsafe.methods.sysid.recording import PROTOCOLS, SETTLE_SECONDS, Recording
from fallsafe.params import Parameter, ParameterSpace, apply_to_model
from fallsafe.sim.sensors import roll_pitch_yaw

#: the bodies a robot's model must have for the parameters that name them
_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


class RobotModel:
    """A robot to identify: its suspended and ground models, joints, standing pose and
    parameters. `RobotModel.quadruped()` is fallsafe's own; `RobotModel.from_file` reads an
    MJCF whose names follow the quadruped's (a free-jointed `torso`, the legs' joints)."""

    def __init__(
        self,
        suspended: mujoco.MjModel,
        ground: mujoco.MjModel,
        joint_names: Sequence[str],
        stand: np.ndarray,
        stand_height: float,
        parameters: Sequence[Parameter],
    ):
        self.nominal = {"suspended": suspended, "ground": ground}
        self.joint_names = tuple(joint_names)
        self.stand = np.asarray(stand, dtype=float)
        self.stand_height = float(stand_height)
        self.space = ParameterSpace({p.name: p.bounds for p in parameters}, parameters=parameters)
        for protocol, model in self.nominal.items():
            missing = [
                j
                for j in self.joint_names
                if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) < 0
            ]
            if missing:
                raise FallsafeError(f"the {protocol} model has no joints {missing}")
            if model.nu != len(self.joint_names):
                raise FallsafeError(
                    f"the {protocol} model has {model.nu} actuators: expected one servo per "
                    f"joint ({len(self.joint_names)})"
                )

    @classmethod
    def quadruped(cls, elliptic_cones: bool = False) -> RobotModel:
        from fallsafe.bodies import quadruped

        return cls(
            quadruped.build(suspended=True, elliptic_cones=elliptic_cones),
            quadruped.build(elliptic_cones=elliptic_cones),
            quadruped.joint_names(),
            quadruped.stand_pose(),
            0.283,
            quadruped.PARAMETERS,
        )

    @classmethod
    def from_file(cls, path: str | Path) -> RobotModel:
        """A robot from an MJCF file with the quadruped's names: a `torso` body on a free
        joint, the 12 joints of `fallsafe.bodies.quadruped.joint_names()` each with one
        actuator, a geom named `floor`. Its suspended model is the same with the torso fixed
        0.6 m above the floor."""
        from fallsafe.bodies import quadruped

        path = Path(path)
        try:
            spec = mujoco.MjSpec.from_file(str(path))
            ground = spec.compile()
        except (ValueError, OSError) as err:
            first = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise FallsafeError(f"model file '{path}' does not load ({first})") from None
        needed = {
            "torso",
            *(f"{leg}_{part}" for leg in quadruped.LEGS for part in ("thigh", "calf")),
        }
        missing = sorted(
            b for b in needed if mujoco.mj_name2id(ground, mujoco.mjtObj.mjOBJ_BODY, b) < 0
        )
        if missing:
            raise FallsafeError(
                f"model file '{path}' has no bodies {missing}: expected the quadruped's names "
                "(torso, <leg>_thigh, <leg>_calf for legs FR, FL, RR, RL)"
            )
        if mujoco.mj_name2id(ground, mujoco.mjtObj.mjOBJ_GEOM, "floor") < 0:
            raise FallsafeError(f"model file '{path}' has no geom named 'floor'")
        torso = spec.body("torso")
        free = [j for j in torso.joints if j.type == mujoco.mjtJoint.mjJNT_FREE]
        if not free:
            raise FallsafeError(f"model file '{path}': the torso has no free joint")
        spec.delete(free[0])
        torso.pos = [torso.pos[0], torso.pos[1], 0.6]
        suspended = spec.compile()
        return cls(
            suspended,
            ground,
            quadruped.joint_names(),
            quadruped.stand_pose(),
            float(ground.body("torso").pos[2]),
            quadruped.PARAMETERS,
        )

    def model(self, protocol: str, values: Mapping[str, float]) -> mujoco.MjModel:
        """A copy of the `protocol` model with parameter `values` applied."""
        nominal = self.nominal[protocol]
        model = copy.deepcopy(nominal)
        apply_to_model(model, nominal, values, lookup=self.space.get)
        return model

    def initial_state(self, protocol: str) -> np.ndarray:
        """The full physics state of standing at rest (before settling on the ground)."""
        model = self.nominal[protocol]
        data = mujoco.MjData(model)
        qadr = [model.joint(j).qposadr[0] for j in self.joint_names]
        data.qpos[qadr] = self.stand
        if protocol == "ground":
            data.qpos[2] = self.stand_height
        state = np.empty(mujoco.mj_stateSize(model, _STATE))
        mujoco.mj_getState(model, data, state, _STATE)
        return state


def state_columns(model: mujoco.MjModel, joint_names: Sequence[str]) -> tuple[np.ndarray, ...]:
    """Where the joint angles, joint velocities and torso quaternion (or None when the
    torso is fixed) sit in a full-physics state vector [time, qpos, qvel]."""
    qadr = np.array([model.joint(j).qposadr[0] for j in joint_names])
    vadr = np.array([model.joint(j).dofadr[0] for j in joint_names])
    free = model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE if model.njnt else False
    quat = np.arange(4) + 1 + 3 if free else None
    return 1 + qadr, 1 + model.nq + vadr, quat


class Simulator:
    """Replays recordings on many models with a thread pool of `threads` (kept open)."""

    def __init__(self, robot: RobotModel, threads: int = 1):
        self.robot = robot
        self.threads = max(1, int(threads))
        self._pool = rollout.Rollout(nthread=self.threads) if self.threads > 1 else None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def simulate(self, recording: Recording, values: Sequence[Mapping[str, float]]) -> np.ndarray:
        """States (len(values), N, T, S): the recording's commands replayed on the robot
        with each parameter set of `values`."""
        out = np.empty((len(values), *recording.states.shape))
        for protocol in PROTOCOLS:
            index = [i for i, p in enumerate(recording.protocol) if p == protocol]
            if not index:
                continue
            models = [self.robot.model(protocol, v) for v in values]
            out[:, index] = self._replay(
                protocol, models, recording.commands[index], recording.rate_hz
            )
        return out

    def _replay(
        self, protocol: str, models: list[mujoco.MjModel], commands: np.ndarray, rate: float
    ) -> np.ndarray:
        model = models[0]
        dt = model.opt.timestep
        n, t, _ = commands.shape
        settle = int(round(SETTLE_SECONDS / dt)) if protocol == "ground" else 0
        steps = int(round(t / (rate * dt)))
        # Zero-order hold: physics step i (at time i dt) runs command floor(i dt rate).
        hold = np.minimum((np.arange(steps) * dt * rate + 1e-9).astype(int), t - 1)
        control = np.concatenate(
            [np.broadcast_to(self.robot.stand, (n, settle, model.nu)), commands[:, hold]], axis=1
        )
        # The state after sample k's interval: after step round((k + 1) / (rate dt)).
        sample = settle + np.round((np.arange(t) + 1) / (rate * dt)).astype(int) - 1
        batch_models = [m for m in models for _ in range(n)]
        control = np.tile(control, (len(models), 1, 1))
        initial = self.robot.initial_state(protocol)
        datas = [mujoco.MjData(model) for _ in range(self.threads)]
        kwargs = dict(initial_state=initial[None], control=control, skip_checks=False)
        if self._pool is None:
            states, _ = rollout.rollout(batch_models, datas[0], **kwargs)
        else:
            states, _ = self._pool.rollout(batch_models, datas, **kwargs)
        states = states[:, sample]
        angles, velocities, quat = state_columns(model, self.robot.joint_names)
        tilt = (
            roll_pitch_yaw(states[..., quat])[..., :2]
            if quat is not None
            else np.zeros((*states.shape[:2], 2))
        )
        out = np.concatenate([states[..., angles], states[..., velocities], tilt], axis=-1)
        return out.reshape(len(models), n, t, -1)
