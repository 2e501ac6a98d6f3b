"""An A1-sized quadruped built in code with MjSpec: a floating torso, four 3-hinge legs,
PD position servos and soft ground whose contact stiffness and damping are parameters.

Figures from Unitree's public A1 description (`a1_description` URDF, BSD-3-Clause):

| part | figure |
|---|---|
| torso | 4.713 kg box 0.267 x 0.194 x 0.114 m |
| hip (abduction) link | 0.696 kg, joint at (+/-0.183, +/-0.047, 0) m from the torso's centre |
| thigh | 1.013 kg, 0.2 m, 0.08505 m outboard of the abduction axis |
| calf (with foot) | 0.226 kg, 0.2 m, foot sphere of radius 0.02 m |
| joint ranges | abduction +/-0.803, hip -1.047 to 4.189, knee -2.697 to -0.916 rad |

Total 12.45 kg. Servos are limited to `TORQUE_LIMIT` (30 N m; the real motors give 33.5).
Physics runs at 500 Hz. Joint angles: the hip's positive angle swings the foot backward,
the knee's (always negative) folds the calf forward, as on the A1.

Legs are named FR, FL, RR, RL (front/rear, right/left), joints `<leg>_abduction`,
`<leg>_hip`, `<leg>_knee`, servos `<joint>_servo`, feet geoms `<leg>_foot`.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from fallsafe.bodies.spec import robot_on_floor, set_servo_gains
from fallsafe.params import Parameter, Target

TIMESTEP = 0.002  # s, 500 Hz
TORQUE_LIMIT = 30.0  # N m
TORSO_MASS = 4.713  # kg
TORSO_SIZE = (0.267, 0.194, 0.114)  # m, full lengths
HIP_MASS = 0.696  # kg
THIGH_MASS = 1.013  # kg
CALF_MASS = 0.226  # kg, foot included
HIP_OFFSET = (0.183, 0.047)  # m, abduction joint from the torso's centre (x, y)
THIGH_OFFSET = 0.08505  # m, thigh outboard of the abduction axis
THIGH_LENGTH = 0.2  # m
CALF_LENGTH = 0.2  # m
FOOT_RADIUS = 0.02  # m
ABDUCTION_RANGE = (-0.803, 0.803)  # rad
HIP_RANGE = (-1.047, 4.189)
KNEE_RANGE = (-2.697, -0.916)
KP = 60.0  # N m / rad, nominal servo gain
KD = 2.0  # N m s / rad
JOINT_DAMPING = 0.5  # N m s / rad
ARMATURE = 0.01  # kg m^2, the geared motors' rotor inertia seen at each joint
CONTACT_STIFFNESS = 5000.0  # 1/s^2, MuJoCo's direct solref (-stiffness, -damping)
CONTACT_DAMPING = 100.0  # 1/s
GROUND_FRICTION = 0.8

LEGS = ("FR", "FL", "RR", "RL")
JOINTS = ("abduction", "hip", "knee")
#: standing joint angles per leg (abduction, hip, knee), rad; the torso sits ~0.27 m high
STAND = (0.0, 0.8, -1.6)


def leg_side(leg: str) -> float:
    """+1 for a left leg, -1 for a right one."""
    return 1.0 if leg.endswith("L") else -1.0


def joint_names() -> list[str]:
    """The 12 actuated joints, leg by leg in `LEGS` order."""
    return [f"{leg}_{joint}" for leg in LEGS for joint in JOINTS]


def stand_pose() -> np.ndarray:
    """The 12 standing joint angles (rad), in `joint_names()` order."""
    return np.tile(np.asarray(STAND), len(LEGS))


def _thighs() -> tuple[str, ...]:
    return tuple(f"{leg}_thigh" for leg in LEGS)


def _calves() -> tuple[str, ...]:
    return tuple(f"{leg}_calf" for leg in LEGS)


#: The quadruped's dynamics parameters; observable: gains and masses, hidden: the rest.
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("kp", Target.PD_KP, KP, "N m/rad", (5.0, 300.0), True, "servo stiffness"),
    Parameter("kd", Target.PD_KD, KD, "N m s/rad", (0.05, 20.0), True, "servo damping"),
    Parameter(
        "torso_mass", Target.BODY_MASS, TORSO_MASS, "kg", (1.0, 20.0), True, "torso", ("torso",)
    ),
    Parameter(
        "thigh_mass", Target.BODY_MASS, THIGH_MASS, "kg", (0.2, 5.0), True, "each thigh", _thighs()
    ),
    Parameter(
        "calf_mass", Target.BODY_MASS, CALF_MASS, "kg", (0.05, 2.0), True, "each calf", _calves()
    ),
    Parameter(
        "damping",
        Target.JOINT_DAMPING,
        JOINT_DAMPING,
        "N m s/rad",
        (0.0, 10.0),
        False,
        "every leg joint",
    ),
    Parameter(
        "contact_stiffness",
        Target.CONTACT_STIFFNESS,
        CONTACT_STIFFNESS,
        "1/s^2",
        (100.0, 1e5),
        False,
        "the ground under the feet (mass-normalised)",
    ),
    Parameter(
        "contact_damping",
        Target.CONTACT_DAMPING,
        CONTACT_DAMPING,
        "1/s",
        (1.0, 1000.0),
        False,
        "the ground under the feet (mass-normalised)",
    ),
    Parameter(
        "friction",
        Target.GROUND_FRICTION,
        GROUND_FRICTION,
        "",
        (0.05, 3.0),
        False,
        "sliding friction of the floor",
    ),
    Parameter(
        "sensor_delay", Target.SENSOR_DELAY, 0.0, "s", (0.0, 0.1), False, "observation latency"
    ),
)


def build(suspended: bool = False, elliptic_cones: bool = False) -> mujoco.MjModel:
    """The compiled `build_spec(suspended, elliptic_cones)`."""
    return build_spec(suspended, elliptic_cones).compile()


def build_spec(suspended: bool = False, elliptic_cones: bool = False) -> mujoco.MjSpec:
    """The quadruped at its nominal figures, standing on the floor (`suspended`: the torso
    fixed 0.6 m above it, as when a robot hangs in a harness). Set parameter values with
    `fallsafe.params.apply_to_model` and this module's `PARAMETERS`.

    `elliptic_cones`: MuJoCo's elliptic friction cones with a higher impedance ratio
    instead of its default pyramidal cones (a second contact model)."""
    spec = robot_on_floor("quadruped", TIMESTEP, 20.0, 3.0)
    floor = spec.worldbody.geoms[0]
    floor.friction = [GROUND_FRICTION, 0.005, 0.0001]
    # The floor's softness and friction decide every contact with it (priority over the
    # feet's), so contact stiffness, damping and friction are the ground's parameters.
    floor.solref = [-CONTACT_STIFFNESS, -CONTACT_DAMPING]
    floor.priority = 1
    if elliptic_cones:
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
    height = 0.6 if suspended else 0.30
    torso = spec.worldbody.add_body(name="torso", pos=[0, 0, height])
    if not suspended:
        torso.add_freejoint(name="root")
    torso.mass = TORSO_MASS
    torso.ipos = [0, 0, 0]  # stated, so that to_xml writes the inertial out
    lx, ly, lz = TORSO_SIZE
    torso.inertia = [TORSO_MASS / 12 * (b * b + c * c) for b, c in ((ly, lz), (lx, lz), (lx, ly))]
    torso.add_geom(name="torso", type=mujoco.mjtGeom.mjGEOM_BOX, size=[lx / 2, ly / 2, lz / 2])
    torso.add_site(name="imu", pos=[0, 0, 0])
    for leg in LEGS:
        _add_leg(spec, torso, leg)
    spec.add_sensor(
        name="gyro",
        type=mujoco.mjtSensor.mjSENS_GYRO,
        objname="imu",
        objtype=mujoco.mjtObj.mjOBJ_SITE,
    )
    spec.add_sensor(
        name="accelerometer",
        type=mujoco.mjtSensor.mjSENS_ACCELEROMETER,
        objname="imu",
        objtype=mujoco.mjtObj.mjOBJ_SITE,
    )
    return spec


def _add_leg(spec: mujoco.MjSpec, torso: mujoco.MjsBody, leg: str) -> None:
    side = leg_side(leg)
    front = 1.0 if leg.startswith("F") else -1.0
    hip = torso.add_body(name=f"{leg}_hip", pos=[front * HIP_OFFSET[0], side * HIP_OFFSET[1], 0])
    hip.mass = HIP_MASS
    hip.ipos = [0, 0, 0]
    hip.inertia = [4.7e-4, 8.1e-4, 5.5e-4]
    hip.add_joint(name=f"{leg}_abduction", axis=[1, 0, 0], range=list(ABDUCTION_RANGE))
    hip.add_geom(
        name=f"{leg}_hip",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.046, 0.02, 0],
        quat=[0.7071068, 0.7071068, 0, 0],
        contype=0,
        conaffinity=0,
    )
    thigh = hip.add_body(name=f"{leg}_thigh", pos=[0, side * THIGH_OFFSET, 0])
    thigh.mass = THIGH_MASS
    thigh.ipos = [0, 0, -0.03]
    thigh.inertia = [5.5e-3, 5.1e-3, 1.4e-3]
    thigh.add_joint(name=f"{leg}_hip", axis=[0, 1, 0], range=list(HIP_RANGE))
    thigh.add_geom(
        name=f"{leg}_thigh",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -THIGH_LENGTH],
        size=[0.02, 0, 0],
        contype=0,
        conaffinity=0,
    )
    calf = thigh.add_body(name=f"{leg}_calf", pos=[0, 0, -THIGH_LENGTH])
    calf.mass = CALF_MASS
    calf.ipos = [0, 0, -0.12]
    calf.inertia = [1.2e-3, 1.2e-3, 3e-5]
    calf.add_joint(name=f"{leg}_knee", axis=[0, 1, 0], range=list(KNEE_RANGE))
    calf.add_geom(
        name=f"{leg}_calf",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -CALF_LENGTH + FOOT_RADIUS],
        size=[0.012, 0, 0],
        contype=0,
        conaffinity=0,
    )
    foot = calf.add_geom(
        name=f"{leg}_foot",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, -CALF_LENGTH],
        size=[FOOT_RADIUS, 0, 0],
    )
    foot.friction = [GROUND_FRICTION, 0.005, 0.0001]
    for joint in JOINTS:
        name = f"{leg}_{joint}"
        actuator = spec.add_actuator(
            name=f"{name}_servo", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        set_servo_gains(actuator, KP, KD)
        actuator.forcelimited = True
        actuator.forcerange = [-TORQUE_LIMIT, TORQUE_LIMIT]
    for joint in JOINTS:
        spec.joint(f"{leg}_{joint}").damping = [JOINT_DAMPING, 0.0, 0.0]
        spec.joint(f"{leg}_{joint}").armature = ARMATURE


def apply(model: mujoco.MjModel, nominal: mujoco.MjModel, values: Mapping[str, float]) -> None:
    """Write the quadruped's parameter `values` (names from `PARAMETERS`) into `model`."""
    from fallsafe.params import ParameterSpace, apply_to_model

    space = ParameterSpace({p.name: p.bounds for p in PARAMETERS}, parameters=PARAMETERS)
    apply_to_model(model, nominal, values, lookup=space.get)
