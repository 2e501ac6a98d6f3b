"""Quadrupeds built in code with MjSpec: a floating torso, four 3-hinge legs, PD position
servos and soft ground whose contact stiffness and damping are parameters. `A1` (the
default, about 12 kg) and `ALIENGO` (about 20 kg) are their figures (`QuadrupedFigures`).

Figures from Unitree's public A1 description (`a1_description` URDF, BSD-3-Clause):

| part | figure |
|---|---|
| torso | 4.713 kg box 0.267 x 0.194 x 0.114 m |
| hip (abduction) link | 0.696 kg, joint at (+/-0.183, +/-0.047, 0) m from the torso's centre |
| thigh | 1.013 kg, 0.2 m, 0.08505 m outboard of the abduction axis |
| calf (with foot) | 0.226 kg, 0.2 m, foot sphere of radius 0.02 m |
| joint ranges | abduction +/-0.803, hip -1.047 to 4.189, knee -2.697 to -0.916 rad |

Total 12.45 kg. Servos are limited to `TORQUE_LIMIT` (30 N m; the real motors give 33.5).

`ALIENGO`, from Unitree's public Aliengo description (`aliengo_description` URDF): torso
9.041 kg (collision box 0.647 x 0.15 x 0.112 m, the URDF's diagonal inertia), hip links
1.993 kg at (+/-0.2399, +/-0.051, 0) m, thighs 0.639 kg and 0.25 m, 0.083 m outboard,
calves 0.207 kg and 0.25 m with a 0.06 kg foot of radius 0.0265 m (counted in the calf:
their combined centre of mass and inertia), joint ranges abduction +/-1.222, hip
(thigh) -2.094 to 4.189, knee -2.775 to -0.646 rad, 44.4 N m motors: 20.6 kg in all.
The servos' gains (120 N m/rad, 2 N m s/rad) are ours: at 80 the stance legs sag by
0.1 rad.
Physics runs at 500 Hz. Joint angles: the hip's positive angle swings the foot backward,
the knee's (always negative) folds the calf forward, as on the A1.

Legs are named FR, FL, RR, RL (front/rear, right/left), joints `<leg>_abduction`,
`<leg>_hip`, `<leg>_knee`, servos `<joint>_servo`, feet geoms `<leg>_foot`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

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


@dataclass(frozen=True)
class QuadrupedFigures:
    """One quadruped's figures: masses (kg), lengths (m), inertias (kg m^2, diagonal, about
    the link's centre of mass), joint ranges (rad), servo gains and torque limit."""

    name: str
    torso_mass: float
    torso_size: tuple[float, float, float]
    hip_mass: float
    thigh_mass: float
    calf_mass: float
    hip_offset: tuple[float, float]
    thigh_offset: float
    thigh_length: float
    calf_length: float
    foot_radius: float
    abduction_range: tuple[float, float]
    hip_range: tuple[float, float]
    knee_range: tuple[float, float]
    kp: float
    kd: float
    torque_limit: float
    hip_inertia: tuple[float, float, float]
    thigh_inertia: tuple[float, float, float]
    calf_inertia: tuple[float, float, float]
    thigh_com: float  # m below the hip axis
    calf_com: float  # m below the knee
    spawn_height: float  # m, the torso's height in the built model (it drops onto its feet)
    #: None: a uniform box's inertia of the torso's mass and size
    torso_inertia: tuple[float, float, float] | None = None


A1 = QuadrupedFigures(
    "a1", TORSO_MASS, TORSO_SIZE, HIP_MASS, THIGH_MASS, CALF_MASS, HIP_OFFSET, THIGH_OFFSET,
    THIGH_LENGTH, CALF_LENGTH, FOOT_RADIUS, ABDUCTION_RANGE, HIP_RANGE, KNEE_RANGE, KP, KD,
    TORQUE_LIMIT, hip_inertia=(4.7e-4, 8.1e-4, 5.5e-4), thigh_inertia=(5.5e-3, 5.1e-3, 1.4e-3),
    calf_inertia=(1.2e-3, 1.2e-3, 3e-5), thigh_com=0.03, calf_com=0.12,
    spawn_height=0.30,
)  # fmt: skip
ALIENGO = QuadrupedFigures(
    "aliengo", 9.041, (0.647, 0.15, 0.112), 1.993, 0.639, 0.267, (0.2399, 0.051), 0.083,
    0.25, 0.25, 0.0265, (-1.222, 1.222), (-2.094, 4.189), (-2.775, -0.646), 120.0, 2.0, 44.4,
    hip_inertia=(2.9e-3, 4.9e-3, 5.6e-3), thigh_inertia=(5.7e-3, 5.8e-3, 3.7e-4),
    calf_inertia=(6.90e-3, 6.91e-3, 5.6e-5), thigh_com=0.048, calf_com=0.167,
    spawn_height=0.40,
    torso_inertia=(0.0333, 0.1612, 0.1746),
)  # fmt: skip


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


def build(
    suspended: bool = False, elliptic_cones: bool = False, figures: QuadrupedFigures = A1
) -> mujoco.MjModel:
    """The compiled `build_spec(suspended, elliptic_cones, figures)`."""
    return build_spec(suspended, elliptic_cones, figures).compile()


def build_spec(
    suspended: bool = False, elliptic_cones: bool = False, figures: QuadrupedFigures = A1
) -> mujoco.MjSpec:
    """The quadruped of `figures` (the A1 by default), standing on the floor
    (`suspended`: the torso fixed 0.6 m above it, as when a robot hangs in a harness). Set
    parameter values with `fallsafe.params.apply_to_model` and the figures' parameters
    (`PARAMETERS` for the A1).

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
    f = figures
    height = 0.6 if suspended else f.spawn_height
    torso = spec.worldbody.add_body(name="torso", pos=[0, 0, height])
    if not suspended:
        torso.add_freejoint(name="root")
    torso.mass = f.torso_mass
    torso.ipos = [0, 0, 0]  # stated, so that to_xml writes the inertial out
    lx, ly, lz = f.torso_size
    box = [f.torso_mass / 12 * (b * b + c * c) for b, c in ((ly, lz), (lx, lz), (lx, ly))]
    torso.inertia = list(f.torso_inertia) if f.torso_inertia is not None else box
    torso.add_geom(name="torso", type=mujoco.mjtGeom.mjGEOM_BOX, size=[lx / 2, ly / 2, lz / 2])
    torso.add_site(name="imu", pos=[0, 0, 0])
    for leg in LEGS:
        _add_leg(spec, torso, leg, f)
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


def _add_leg(spec: mujoco.MjSpec, torso: mujoco.MjsBody, leg: str, f: QuadrupedFigures) -> None:
    side = leg_side(leg)
    front = 1.0 if leg.startswith("F") else -1.0
    hip = torso.add_body(
        name=f"{leg}_hip", pos=[front * f.hip_offset[0], side * f.hip_offset[1], 0]
    )
    hip.mass = f.hip_mass
    hip.ipos = [0, 0, 0]
    hip.inertia = list(f.hip_inertia)
    hip.add_joint(name=f"{leg}_abduction", axis=[1, 0, 0], range=list(f.abduction_range))
    hip.add_geom(
        name=f"{leg}_hip",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.046, 0.02, 0],
        quat=[0.7071068, 0.7071068, 0, 0],
        contype=0,
        conaffinity=0,
    )
    thigh = hip.add_body(name=f"{leg}_thigh", pos=[0, side * f.thigh_offset, 0])
    thigh.mass = f.thigh_mass
    thigh.ipos = [0, 0, -f.thigh_com]
    thigh.inertia = list(f.thigh_inertia)
    thigh.add_joint(name=f"{leg}_hip", axis=[0, 1, 0], range=list(f.hip_range))
    thigh.add_geom(
        name=f"{leg}_thigh",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -f.thigh_length],
        size=[0.02, 0, 0],
        contype=0,
        conaffinity=0,
    )
    calf = thigh.add_body(name=f"{leg}_calf", pos=[0, 0, -f.thigh_length])
    calf.mass = f.calf_mass
    calf.ipos = [0, 0, -f.calf_com]
    calf.inertia = list(f.calf_inertia)
    calf.add_joint(name=f"{leg}_knee", axis=[0, 1, 0], range=list(f.knee_range))
    calf.add_geom(
        name=f"{leg}_calf",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -f.calf_length + f.foot_radius],
        size=[0.012, 0, 0],
        contype=0,
        conaffinity=0,
    )
    foot = calf.add_geom(
        name=f"{leg}_foot",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        pos=[0, 0, -f.calf_length],
        size=[f.foot_radius, 0, 0],
    )
    foot.friction = [GROUND_FRICTION, 0.005, 0.0001]
    for joint in JOINTS:
        name = f"{leg}_{joint}"
        actuator = spec.add_actuator(
            name=f"{name}_servo", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        set_servo_gains(actuator, f.kp, f.kd)
        actuator.forcelimited = True
        actuator.forcerange = [-f.torque_limit, f.torque_limit]
    for joint in JOINTS:
        spec.joint(f"{leg}_{joint}").damping = [JOINT_DAMPING, 0.0, 0.0]
        spec.joint(f"{leg}_{joint}").armature = ARMATURE


def apply(
    model: mujoco.MjModel,
    nominal: mujoco.MjModel,
    values: Mapping[str, float],
    parameters: tuple[Parameter, ...] = PARAMETERS,
) -> None:
    """Write the parameter `values` (names from `parameters`: the A1's `PARAMETERS` by
    default, `ALIENGO_PARAMETERS` for the Aliengo) into `model`."""
    from fallsafe.params import ParameterSpace, apply_to_model

    space = ParameterSpace({p.name: p.bounds for p in parameters}, parameters=parameters)
    apply_to_model(model, nominal, values, lookup=space.get)


def _servos(joint: str) -> tuple[str, ...]:
    return tuple(f"{leg}_{joint}_servo" for leg in LEGS)


def _joints(joint: str) -> tuple[str, ...]:
    return tuple(f"{leg}_{joint}" for leg in LEGS)


def _aliengo_parameters() -> tuple[Parameter, ...]:
    f = ALIENGO
    observable = [
        Parameter("kp_hip", Target.PD_KP, f.kp, "N m/rad", (5.0, 400.0), True,
                  "abduction and hip servos' stiffness", _servos("abduction") + _servos("hip")),
        Parameter("kp_knee", Target.PD_KP, f.kp, "N m/rad", (5.0, 400.0), True,
                  "knee servos' stiffness", _servos("knee")),
        Parameter("kd", Target.PD_KD, f.kd, "N m s/rad", (0.05, 20.0), True, "servo damping"),
        Parameter("torque_limit", Target.TORQUE_LIMIT, f.torque_limit, "N m", (5.0, 100.0),
                  True, "every servo's largest torque"),
        Parameter("torso_mass", Target.BODY_MASS, f.torso_mass, "kg", (2.0, 30.0), True,
                  "torso", ("torso",)),
    ]  # fmt: skip
    for leg in LEGS:
        for link, mass in (("hip", f.hip_mass), ("thigh", f.thigh_mass), ("calf", f.calf_mass)):
            observable.append(
                Parameter(f"{leg}_{link}_mass", Target.BODY_MASS, mass, "kg",
                          (0.05, 10.0), True, f"{leg}'s {link} link", (f"{leg}_{link}",))
            )  # fmt: skip
    hidden = []
    for joint in JOINTS:
        hidden += [
            Parameter(f"{joint}_damping", Target.JOINT_DAMPING, JOINT_DAMPING, "N m s/rad",
                      (0.0, 10.0), False, f"every {joint} joint's damping", _joints(joint)),
            Parameter(f"{joint}_friction", Target.JOINT_FRICTION, 0.0, "N m", (0.0, 5.0),
                      False, f"every {joint} joint's dry friction", _joints(joint)),
        ]  # fmt: skip
    hidden += [p for p in PARAMETERS if p.name in
               ("contact_stiffness", "contact_damping", "friction", "sensor_delay")]  # fmt: skip
    return (*observable, *hidden)


#: The Aliengo's parameters: observable (17) gains, torque limit and every link's mass;
#: hidden (10) each joint kind's damping and dry friction, the ground's softness and
#: friction, sensing delay.
ALIENGO_PARAMETERS: tuple[Parameter, ...] = _aliengo_parameters()
