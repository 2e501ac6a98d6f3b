"""The one place that writes parameter values into a compiled MuJoCo model.

Values apply relative to the nominal model, so applying twice does not compound.
Build-stage values (link lengths) go to the body builder; task-stage values (sensor
delay) to the task. `split_by_stage` sorts a value dict for those.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import mujoco
import numpy as np

from fallsafe.errors import FallsafeError
from fallsafe.params.parameter import Parameter, Stage, Target, get

SERVO_SUFFIX = "_servo"


def split_by_stage(
    values: Mapping[str, float], lookup: Callable[[str], Parameter] = get
) -> dict[Stage, dict[str, float]]:
    """`values` sorted by the stage at which each takes effect (checked against bounds)."""
    out: dict[Stage, dict[str, float]] = {stage: {} for stage in Stage}
    for name, value in values.items():
        parameter = lookup(name)
        out[parameter.target.stage][name] = parameter.check(value)
    return out


def servo_actuators(model: mujoco.MjModel) -> np.ndarray:
    return np.array(
        [i for i in range(model.nu) if model.actuator(i).name.endswith(SERVO_SUFFIX)], dtype=int
    )


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: tuple[str, ...], name: str):
    ids = []
    for n in names:
        i = mujoco.mj_name2id(model, kind, n)
        if i < 0:
            raise FallsafeError(f"parameter '{name}' names '{n}', which the model does not have")
        ids.append(i)
    return np.array(ids, dtype=int)


def apply_to_model(
    model: mujoco.MjModel,
    nominal: mujoco.MjModel,
    values: Mapping[str, float],
    lookup: Callable[[str], Parameter] = get,
) -> None:
    """Write model-stage `values` into `model`, starting from `nominal`'s figures.

    Parameters apply in the order given; where two act on the same body, the later wins.
    `lookup` finds a Parameter by name (a task's `ParameterSpace.get`; the registry by
    default). After mass changes the model's derived constants are recomputed (subtree
    masses, and the inverse weights that scale contact softness)."""
    masses_changed = False
    for name, value in values.items():
        parameter = lookup(name)
        value = parameter.check(value)
        target = parameter.target
        if target.stage is not Stage.MODEL:
            continue
        hinges = model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
        if target in (Target.MASS_SCALE, Target.BODY_MASS):
            bodies = (
                _ids(model, mujoco.mjtObj.mjOBJ_BODY, parameter.selector, name)
                if parameter.selector
                else np.arange(1, model.nbody)
            )
            if target is Target.MASS_SCALE:
                scale = np.full(len(bodies), value)
            else:
                scale = value / nominal.body_mass[bodies]
            model.body_mass[bodies] = nominal.body_mass[bodies] * scale
            model.body_inertia[bodies] = nominal.body_inertia[bodies] * scale[:, None]
            masses_changed = True
        elif target in (Target.JOINT_DAMPING, Target.JOINT_FRICTION):
            joints = (
                _ids(model, mujoco.mjtObj.mjOBJ_JOINT, parameter.selector, name)
                if parameter.selector
                else np.flatnonzero(hinges)
            )
            dofs = model.jnt_dofadr[joints]
            if target is Target.JOINT_DAMPING:
                model.dof_damping[dofs] = value
            else:
                model.dof_frictionloss[dofs] = value
        elif target is Target.TORQUE_LIMIT:
            limited = model.jnt_actfrclimited.astype(bool) & hinges
            model.jnt_actfrcrange[limited] = [-value, value]
            servo_ids = servo_actuators(model)
            # A servo limited by its own force range (the quadrupeds') has that as its limit.
            capped = servo_ids[model.actuator_forcelimited[servo_ids].astype(bool)]
            model.actuator_forcerange[capped] = [-value, value]
            servos = set(servo_ids.tolist())
            for i in range(model.nu):
                if i not in servos:
                    model.actuator_ctrlrange[i] = [-value, value]
        elif target in (Target.PD_KP, Target.PD_KD):
            servos = (
                _ids(model, mujoco.mjtObj.mjOBJ_ACTUATOR, parameter.selector, name)
                if parameter.selector
                else servo_actuators(model)
            )
            for i in servos:
                if target is Target.PD_KP:
                    model.actuator_gainprm[i, 0] = value
                    model.actuator_biasprm[i, 1] = -value
                else:
                    model.actuator_biasprm[i, 2] = -value
        elif target is Target.GROUND_FRICTION:
            floor = model.geom_bodyid == 0
            model.geom_friction[floor, 0] = value
            # Contacts take the larger friction of the two geoms unless one has priority.
            model.geom_priority[floor] = model.geom_priority[~floor].max(initial=0) + 1
        elif target in (Target.CONTACT_STIFFNESS, Target.CONTACT_DAMPING):
            geoms = (
                _ids(model, mujoco.mjtObj.mjOBJ_GEOM, parameter.selector, name)
                if parameter.selector
                else np.flatnonzero(model.geom_bodyid == 0)
            )
            if np.any(nominal.geom_solref[geoms] > 0):
                raise FallsafeError(
                    f"parameter '{name}' needs the direct contact form solref = (-stiffness, "
                    f"-damping) on {[model.geom(int(g)).name for g in geoms]}"
                )
            model.geom_solref[geoms, 0 if target is Target.CONTACT_STIFFNESS else 1] = -value
        elif target is Target.FRICTION_SCALE:
            model.geom_friction[:, 0] = nominal.geom_friction[:, 0] * value
        else:  # pragma: no cover - every model-stage target is handled above
            raise AssertionError(target)
    if masses_changed:
        mujoco.mj_setConst(model, mujoco.MjData(model))
