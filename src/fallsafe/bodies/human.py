"""A parametric 3D human built in code with MjSpec, scaled from four observable figures.

29 degrees of freedom as in the thesis: a 6-DoF floating pelvis and 23 actuated hinges
(waist 3; per leg hip 3, knee 1, ankle 2; per arm shoulder 3, elbow 1), each driven by
a PD servo (`{joint}_servo`) whose torque the joint's `actfrcrange` saturates.

Segment figures are Dempster's via Winter (*Biomechanics and Motor Control of Human
Movement*, Table 4.1; CC BY 4.0 as BMClab's BSP_DempsterWinter), retyped as fractions:

| segment          | mass / body mass | COM from proximal joint | radius of gyration / length |
|------------------|------------------|-------------------------|-----------------------------|
| pelvis           | 0.142            | 0.105 (L4L5 -> hips)    | box                         |
| torso + head     | 0.355 + 0.081    | 0.37 above L4L5; head   | box + sphere                |
| upper arm        | 0.028            | 0.436                   | 0.322                       |
| forearm + hand   | 0.022            | 0.682 (of the forearm)  | 0.468                       |
| thigh            | 0.100            | 0.433                   | 0.323                       |
| shank            | 0.0465           | 0.433                   | 0.302                       |
| foot             | 0.0145           | mid-foot                | 0.475                       |

Lengths are Winter's fractions of height H (Fig. 4.1, after Drillis and Contini): ankle
height 0.039 H, shoulder height 0.818 H, L4L5 0.07 H above the hip joints, upper arm
0.186 H, forearm 0.146 H, hand 0.108 H, foot width 0.055 H, hip joints 0.05 H and
shoulder joints 0.11 H either side of the midline. Two of the four observable figures
override Winter's: `leg_length` is hip joint to ankle joint (thigh : shank = 0.245 :
0.246), `foot_length` heel to toe (the ankle 0.25 of it ahead of the heel). The rest of
the height above the hips (pelvis, torso, head) keeps Winter's proportions, so any
(height, leg length) builds. Limb radii follow from the segment's mass at 1050 kg/m^3.

The default is a 50th-percentile adult male: 75 kg, 1.75 m (ANSUR II's medians, rounded),
leg length 0.86 m (0.491 H, Winter's thigh plus shank) and foot length 0.26 m.

Joint signs: flexion positive for hips, knees, shoulders and elbows; ankle dorsiflexion
positive; adduction (toward the midline) and internal rotation positive on both sides.
World: z up, x forward, y to the left; the body starts upright at the origin facing +x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from fallsafe.bodies.spec import add_capsule, robot_on_floor, set_servo_gains
from fallsafe.errors import FallsafeError
from fallsafe.params import Parameter, ParameterSpace, Target

TIMESTEP = 0.002  # s
DENSITY = 1050.0  # kg/m^3, soft tissue and bone together

PELVIS = "pelvis"
TORSO = "torso"
SIDES = ("left", "right")
FEET = ("left_foot", "right_foot")
# End effectors of the imitation reward: the sites at the hands and the feet.
END_EFFECTORS = ("left_hand", "right_hand", "left_toe", "right_toe")

WAIST_JOINTS = ("waist_pitch", "waist_roll", "waist_yaw")
LEG_JOINTS = ("hip_flexion", "hip_adduction", "hip_rotation", "knee", "ankle", "ankle_inversion")
ARM_JOINTS = ("shoulder_flexion", "shoulder_adduction", "shoulder_rotation", "elbow")
JOINTS: tuple[str, ...] = (
    WAIST_JOINTS
    + tuple(f"{side}_{j}" for side in SIDES for j in LEG_JOINTS)
    + tuple(f"{side}_{j}" for side in SIDES for j in ARM_JOINTS)
)

# Joint ranges, rad (typical active ranges of motion, generous where walking needs it).
RANGES: dict[str, tuple[float, float]] = {
    "waist_pitch": (-0.5, 1.0),
    "waist_roll": (-0.5, 0.5),
    "waist_yaw": (-0.7, 0.7),
    "hip_flexion": (-0.6, 2.0),
    "hip_adduction": (-0.8, 0.5),
    "hip_rotation": (-0.8, 0.8),
    "knee": (-0.05, 2.4),
    "ankle": (-0.9, 0.6),
    "ankle_inversion": (-0.5, 0.5),
    "shoulder_flexion": (-1.0, 3.0),
    "shoulder_adduction": (-2.5, 0.5),
    "shoulder_rotation": (-1.5, 1.5),
    "elbow": (0.0, 2.5),
}


# Peak torque of each joint type as a fraction of the `torque_limit` parameter (150 N m by
# default), a rounded adult strength profile (ours): legs and trunk flexors at the limit,
# hip ab/adduction 100 N m, hip and waist rotation 50, ankle inversion 40, shoulders 60
# (rotation 40), elbow 50. With every joint at the limit instead, the stance ankle and hip
# resist sideways pushes far beyond what people recover from.
STRENGTH: dict[str, float] = {
    "waist_pitch": 1.0,
    "waist_roll": 0.67,
    "waist_yaw": 0.33,
    "hip_flexion": 1.0,
    "hip_adduction": 0.67,
    "hip_rotation": 0.33,
    "knee": 1.0,
    "ankle": 1.0,
    "ankle_inversion": 0.27,
    "shoulder_flexion": 0.4,
    "shoulder_adduction": 0.4,
    "shoulder_rotation": 0.27,
    "elbow": 0.33,
}


def joint_type(joint: str) -> str:
    """The kind of a joint (a key of RANGES and STRENGTH): 'left_hip_flexion' -> 'hip_flexion'."""
    for side in SIDES:
        if joint.startswith(f"{side}_"):
            return joint[len(side) + 1 :]
    return joint


@dataclass(frozen=True)
class HumanShape:
    """The four observable figures a body is built from."""

    mass: float = 75.0  # kg
    height: float = 1.75  # m
    leg_length: float = 0.86  # m, hip joint to ankle joint
    foot_length: float = 0.26  # m, heel to toe

    def __post_init__(self) -> None:
        for name, (lo, hi) in SHAPE_BOUNDS.items():
            value = getattr(self, name)
            if not lo <= value <= hi:
                raise FallsafeError(f"human {name} {value}: expected within [{lo}, {hi}]")
        if self.leg_length + 0.039 * self.height > 0.75 * self.height:
            raise FallsafeError(
                f"human leg_length {self.leg_length} m with height {self.height} m leaves "
                "too little trunk: expected hip height below 0.75 of the height"
            )

    @property
    def ankle_height(self) -> float:
        return 0.039 * self.height

    @property
    def hip_height(self) -> float:
        """Hip joint height standing upright, m."""
        return self.ankle_height + self.leg_length


# What `HumanShape` accepts: the thesis's ranges with a margin.
SHAPE_BOUNDS = {
    "mass": (40.0, 110.0),
    "height": (1.40, 2.00),
    "leg_length": (0.65, 1.00),
    "foot_length": (0.19, 0.28),
}


# --- parameters: the thesis's training and testing ranges (chapter 5, table 5.x) ----------
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("mass", Target.BODY_DIMENSION, 75.0, "kg", SHAPE_BOUNDS["mass"], True),
    Parameter("height", Target.BODY_DIMENSION, 1.75, "m", SHAPE_BOUNDS["height"], True),
    Parameter("leg_length", Target.BODY_DIMENSION, 0.86, "m", SHAPE_BOUNDS["leg_length"], True),
    Parameter("foot_length", Target.BODY_DIMENSION, 0.26, "m", SHAPE_BOUNDS["foot_length"], True),
    Parameter("joint_damping", Target.JOINT_DAMPING, 0.45, "N m s/rad", (0.0, 5.0), False),
    Parameter("torque_limit", Target.TORQUE_LIMIT, 150.0, "N m", (10.0, 400.0), False),
    Parameter("pd_kp", Target.PD_KP, 625.0, "N m/rad", (50.0, 2000.0), False),
    Parameter("pd_kd", Target.PD_KD, 37.5, "N m s/rad", (5.0, 200.0), False),
    Parameter("sensor_delay", Target.SENSOR_DELAY, 0.04, "s", (0.0, 0.2), False),
)
TRAIN_RANGES = {
    "mass": (45.0, 76.0),
    "height": (1.43, 1.82),
    "leg_length": (0.70, 0.88),
    "foot_length": (0.21, 0.24),
    "joint_damping": (0.3, 0.6),
    "torque_limit": (120.0, 180.0),
    "pd_kp": (500.0, 750.0),
    "pd_kd": (25.0, 50.0),
    "sensor_delay": (0.030, 0.060),
}
TEST_RANGES = {
    "mass": (55.0, 95.0),
    "height": (1.55, 1.97),
    "leg_length": (0.80, 0.95),
    "foot_length": (0.24, 0.26),
    "joint_damping": (0.5, 0.8),
    "torque_limit": (155.0, 200.0),
    "pd_kp": (650.0, 800.0),
    "pd_kd": (30.0, 50.0),
    "sensor_delay": (0.045, 0.070),
}
OBSERVABLE = ("mass", "height", "leg_length", "foot_length")


class PeopleSpace(ParameterSpace):
    """The human's parameters, where a draw is a person: the hidden dynamics uniform on
    their ranges, the body figures by `sample_shape` (legs that fit the height)."""

    def sample(self, rng: np.random.Generator, split: str = "train") -> dict[str, float]:
        values = super().sample(rng, split)
        values.update(sample_shape(rng, split))
        return values


def parameter_space() -> PeopleSpace:
    """The human's observable and hidden parameters with the thesis's ranges."""
    return PeopleSpace(TRAIN_RANGES, TEST_RANGES, parameters=PARAMETERS)


# Leg length and height are sampled jointly: hip joint to ankle is 0.44-0.54 of the height
# in adults (Winter's 0.491 +/- 10%), so a 1.43 m person does not get 0.88 m legs.
LEG_TO_HEIGHT = (0.44, 0.54)


def sample_shape(
    rng: np.random.Generator, split: str = "train", spread: float = 1.0
) -> dict[str, float]:
    """Observable figures of one person: each uniform on its range, the leg length on the
    part of its range that `LEG_TO_HEIGHT` allows for the drawn height. `spread` in [0, 1]
    shrinks every range toward the default body's figure (0: the default body; 1: the
    whole range), for curricula that widen the bodies a policy meets."""
    if split not in ("train", "test"):
        raise FallsafeError(f"split '{split}': expected 'train' or 'test'")
    if not 0.0 <= spread <= 1.0:
        raise FallsafeError(f"spread {spread}: expected within [0, 1]")
    default = HumanShape()
    ranges = {
        name: tuple(
            getattr(default, name) + spread * (bound - getattr(default, name)) for bound in bounds
        )
        for name, bounds in (TRAIN_RANGES if split == "train" else TEST_RANGES).items()
        if name in OBSERVABLE
    }
    height = float(rng.uniform(*ranges["height"]))
    lo = max(ranges["leg_length"][0], LEG_TO_HEIGHT[0] * height)
    hi = min(ranges["leg_length"][1], LEG_TO_HEIGHT[1] * height)
    if lo > hi:  # the ranges do not meet for this height: take the nearer bound
        lo = hi = ranges["leg_length"][0] if hi < ranges["leg_length"][0] else hi
    return {
        "mass": float(rng.uniform(*ranges["mass"])),
        "height": height,
        "leg_length": float(rng.uniform(lo, hi)),
        "foot_length": float(rng.uniform(*ranges["foot_length"])),
    }


def sample_dynamics(
    rng: np.random.Generator, ranges: str = "train", spread: float = 1.0
) -> dict[str, float]:
    """Hidden dynamics of one person (damping, torque limit, PD gains, sensing delay),
    each uniform on its range: 'train', or 'all' (from the lower of the training and
    testing ranges' low ends to the higher of their high ends), shrunk toward the default
    by `spread` as `sample_shape` does."""
    if ranges not in ("train", "all"):
        raise FallsafeError(f"dynamics ranges '{ranges}': expected 'train' or 'all'")
    if not 0.0 <= spread <= 1.0:
        raise FallsafeError(f"spread {spread}: expected within [0, 1]")
    defaults = {p.name: p.default for p in PARAMETERS}
    out = {}
    for name, (low, high) in TRAIN_RANGES.items():
        if name in OBSERVABLE:
            continue
        if ranges == "all":
            low, high = min(low, TEST_RANGES[name][0]), max(high, TEST_RANGES[name][1])
        d = defaults[name]
        out[name] = float(rng.uniform(d + spread * (low - d), d + spread * (high - d)))
    return out


def sample_people(n: int = 15, seed: int = 0, split: str = "train") -> list[dict[str, float]]:
    """Observable figures of `n` people drawn from `split`'s ranges."""
    rng = np.random.default_rng(seed)
    return [sample_shape(rng, split) for _ in range(n)]


def thesis_agents(seed: int = 0, train: int = 10, test: int = 5) -> list[dict]:
    """The thesis's fifteen agents (chapter 5): `train` people with every parameter drawn
    from the training ranges and `test` from the testing ranges. Each: name, split, and
    the values of all nine parameters (observable figures and hidden dynamics)."""
    rng = np.random.default_rng(seed)
    space = parameter_space()
    agents = []
    for split, count in (("train", train), ("test", test)):
        for k in range(count):
            values = space.sample(rng, split)
            agents.append({"name": f"{split}-{k:02d}", "split": split, "params": values})
    return agents


# --- geometry ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Segment:
    """Inertial figures of one body: mass (kg), COM in the body frame, principal inertia."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]


def _rod(mass: float, length: float, rg: float, com_z: float) -> Segment:
    """A limb along -z from its joint: transverse inertia from Winter's radius of gyration,
    axial from a solid cylinder of the segment's density."""
    radius = _radius(mass, length)
    transverse = mass * (rg * length) ** 2
    return Segment(mass, (0.0, 0.0, -com_z), (transverse, transverse, 0.5 * mass * radius**2))


def _box(mass: float, size: tuple[float, float, float], com) -> Segment:
    x, y, z = size
    return Segment(
        mass,
        tuple(com),
        (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12),
    )


def _radius(mass: float, length: float) -> float:
    return float(np.sqrt(mass / (DENSITY * np.pi * length)))


@dataclass(frozen=True)
class Dimensions:
    """Every length of one body, m, derived from a `HumanShape`."""

    shape: HumanShape
    thigh: float = field(init=False)
    shank: float = field(init=False)
    pelvis: float = field(init=False)  # hip joints to L4L5
    torso: float = field(init=False)  # L4L5 to the shoulder joints
    head: float = field(init=False)  # shoulder joints to the top of the head
    hip_offset: float = field(init=False)
    shoulder_offset: float = field(init=False)
    upper_arm: float = field(init=False)
    forearm: float = field(init=False)
    hand: float = field(init=False)
    foot_width: float = field(init=False)

    def __post_init__(self) -> None:
        h = self.shape.height
        set_ = object.__setattr__
        set_(self, "thigh", self.shape.leg_length * 0.245 / 0.491)
        set_(self, "shank", self.shape.leg_length * 0.246 / 0.491)
        # Above the hips Winter gives 0.07 + 0.218 + 0.182 = 0.47 H; keep the proportions.
        above = h - self.shape.hip_height
        set_(self, "pelvis", above * 0.07 / 0.47)
        set_(self, "torso", above * 0.218 / 0.47)
        set_(self, "head", above * 0.182 / 0.47)
        set_(self, "hip_offset", 0.05 * h)
        set_(self, "shoulder_offset", 0.11 * h)
        set_(self, "upper_arm", 0.186 * h)
        set_(self, "forearm", 0.146 * h)
        set_(self, "hand", 0.108 * h)
        set_(self, "foot_width", 0.055 * h)


@dataclass
class HumanOptions:
    """What the builder varies. Damping, torque limits and gains change on the compiled
    model through `fallsafe.params.apply_to_model`; these are the defaults it starts from."""

    shape: HumanShape = field(default_factory=HumanShape)
    timestep: float = TIMESTEP
    kp: float = 625.0
    kd: float = 37.5
    torque_limit: float = 150.0
    damping: float = 0.45
    armature: float = 0.02  # kg m^2, keeps the stiff servos on light arms stable


def build_spec(options: HumanOptions | None = None) -> mujoco.MjSpec:
    """The human on a floor, standing upright, as an editable MjSpec."""
    o = options or HumanOptions()
    shape, dim = o.shape, Dimensions(o.shape)
    m = shape.mass
    spec = robot_on_floor("human", o.timestep, floor_half_size=50.0, light_height=4.0)
    # Body geoms touch the floor but not each other: cheaper, and a walking gait's limbs
    # do not collide.
    spec.default.geom.contype = 2
    spec.default.geom.conaffinity = 1
    spec.geom("floor").contype = 1

    pelvis = spec.worldbody.add_body(name=PELVIS, pos=[0.0, 0.0, shape.hip_height])
    pelvis.add_freejoint(name="root")
    pelvis_size = (0.12 * shape.height * 0.75, 2 * dim.hip_offset + 0.08, dim.pelvis + 0.06)
    _inertial(pelvis, _box(0.142 * m, pelvis_size, (0.0, 0.0, 0.895 * dim.pelvis - 0.02)))
    pelvis.add_geom(
        name="pelvis_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[s / 2 for s in pelvis_size],
        pos=[0.0, 0.0, dim.pelvis / 2],
    )
    pelvis.add_site(name="pelvis_imu", pos=[-pelvis_size[0] / 2, 0.0, dim.pelvis / 2])

    torso = pelvis.add_body(name=TORSO, pos=[0.0, 0.0, dim.pelvis])
    for joint in WAIST_JOINTS:
        _hinge(torso, joint, joint, o)
    _torso_inertial(torso, m, dim)
    depth, width = 0.11 * shape.height, 2 * dim.shoulder_offset - 0.02
    torso.add_geom(
        name="torso_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[depth / 2, width / 2, dim.torso / 2],
        pos=[0.0, 0.0, dim.torso / 2],
    )
    head_radius = 0.45 * dim.head
    torso.add_geom(
        name="head",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[head_radius, 0, 0],
        pos=[0.0, 0.0, dim.torso + dim.head - head_radius],
    )
    torso.add_site(name="head_site", pos=[0.0, 0.0, dim.torso + dim.head - head_radius])

    for sign, side in ((1.0, "left"), (-1.0, "right")):
        _leg(pelvis, side, sign, m, dim, o)
        _arm(torso, side, sign, m, dim, o)

    for joint in JOINTS:
        act = spec.add_actuator(
            name=f"{joint}_servo", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT
        )
        set_servo_gains(act, o.kp, o.kd)
    return spec


def _hinge(body, name: str, kind: str, o: HumanOptions, sign: float = 1.0) -> None:
    """A hinge named `name` of joint type `kind` (a key of RANGES), signed per side so that
    adduction and internal rotation are positive on both."""
    axes = {
        "waist_pitch": (0, 1, 0),
        "waist_roll": (1, 0, 0),
        "waist_yaw": (0, 0, 1),
        "hip_flexion": (0, -1, 0),
        "hip_adduction": (-sign, 0, 0),
        "hip_rotation": (0, 0, -sign),
        "knee": (0, 1, 0),
        "ankle": (0, -1, 0),
        "ankle_inversion": (-sign, 0, 0),
        "shoulder_flexion": (0, -1, 0),
        "shoulder_adduction": (-sign, 0, 0),
        "shoulder_rotation": (0, 0, -sign),
        "elbow": (0, -1, 0),
    }
    body.add_joint(
        name=name,
        type=mujoco.mjtJoint.mjJNT_HINGE,
        axis=list(axes[kind]),
        range=list(RANGES[kind]),
        damping=o.damping,
        armature=o.armature,
        actfrcrange=[-o.torque_limit, o.torque_limit],
    )


def _torso_inertial(torso, m: float, dim: Dimensions) -> None:
    """Thorax-abdomen (COM 0.37 of its length above L4L5) and head (at its centre) as one."""
    depth, width = 0.11 * dim.shape.height, 2 * dim.shoulder_offset
    trunk = _box(0.355 * m, (depth, width, dim.torso), (0.0, 0.0, 0.37 * dim.torso))
    head_z = dim.torso + dim.head * 0.55
    r = 0.45 * dim.head
    head = Segment(0.081 * m, (0.0, 0.0, head_z), (0.4 * 0.081 * m * r * r,) * 3)
    mass = trunk.mass + head.mass
    com = np.array([0.0, 0.0, (trunk.mass * trunk.com[2] + head.mass * head.com[2]) / mass])
    inertia = np.zeros(3)
    for part in (trunk, head):
        dz = part.com[2] - com[2]
        inertia += np.array(part.inertia) + part.mass * np.array([dz * dz, dz * dz, 0.0])
    _inertial(torso, Segment(mass, tuple(com), tuple(inertia)))


def _leg(pelvis, side: str, sign: float, m: float, dim: Dimensions, o: HumanOptions) -> None:
    shape = dim.shape
    thigh = _limb(
        pelvis,
        f"{side}_thigh",
        (0.0, sign * dim.hip_offset, 0.0),
        0.100 * m,
        dim.thigh,
        0.323,
        0.433 * dim.thigh,
    )
    for j in LEG_JOINTS[:3]:
        _hinge(thigh, f"{side}_{j}", j, o, sign)
    shank = _limb(
        thigh,
        f"{side}_shank",
        (0.0, 0.0, -dim.thigh),
        0.0465 * m,
        dim.shank,
        0.302,
        0.433 * dim.shank,
    )
    _hinge(shank, f"{side}_knee", "knee", o, sign)
    shank.add_site(name=f"{side}_knee_site", pos=[0.0, 0.0, 0.0])

    foot = shank.add_body(name=f"{side}_foot", pos=[0.0, 0.0, -dim.shank])
    _hinge(foot, f"{side}_ankle", "ankle", o, sign)
    _hinge(foot, f"{side}_ankle_inversion", "ankle_inversion", o, sign)
    heel, toe = -0.25 * shape.foot_length, 0.75 * shape.foot_length
    half_width, h = dim.foot_width / 2, shape.ankle_height
    size = (shape.foot_length, dim.foot_width, h)
    _inertial(foot, _box(0.0145 * m, size, ((heel + toe) / 2, 0.0, -h / 2)))
    foot.add_geom(
        name=f"{side}_foot_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[s / 2 for s in size],
        pos=[(heel + toe) / 2, 0.0, -h / 2],
        contype=0,
        conaffinity=0,
        group=1,
    )
    # Four spheres make the heel and toe contacts: cheaper than a box, and named.
    contact_r = 0.015
    for where, x in (("heel", heel + contact_r), ("toe", toe - contact_r)):
        for k, y in enumerate((half_width - contact_r, -half_width + contact_r)):
            foot.add_geom(
                name=f"{side}_{where}_{k}",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[contact_r, 0, 0],
                pos=[x, y, -h + contact_r],
            )
        foot.add_site(name=f"{side}_{where}", pos=[x, 0.0, -h])


def _arm(torso, side: str, sign: float, m: float, dim: Dimensions, o: HumanOptions) -> None:
    upper = _limb(
        torso,
        f"{side}_upper_arm",
        (0.0, sign * dim.shoulder_offset, dim.torso),
        0.028 * m,
        dim.upper_arm,
        0.322,
        0.436 * dim.upper_arm,
    )
    for j in ARM_JOINTS[:3]:
        _hinge(upper, f"{side}_{j}", j, o, sign)
    length = dim.forearm + dim.hand
    fore = _limb(
        upper,
        f"{side}_forearm",
        (0.0, 0.0, -dim.upper_arm),
        0.022 * m,
        length,
        0.468 * dim.forearm / length,
        0.682 * dim.forearm,
    )
    _hinge(fore, f"{side}_elbow", "elbow", o, sign)
    fore.add_site(name=f"{side}_hand", pos=[0.0, 0.0, -length])


def _limb(parent, name: str, pos, mass: float, length: float, rg: float, com: float):
    """A limb segment hanging along -z from its joint: Winter's inertia (`_rod`) and a
    capsule of its density's radius, named `{name}_geom`."""
    body = parent.add_body(name=name, pos=list(pos))
    _inertial(body, _rod(mass, length, rg, com))
    r = _radius(mass, length)
    add_capsule(body, (0, 0, -r), (0, 0, -length + r), r, f"{name}_geom")
    return body


def _inertial(body, segment: Segment) -> None:
    body.mass = segment.mass
    body.ipos = list(segment.com)
    body.inertia = list(segment.inertia)
    body.explicitinertial = True


def build(options: HumanOptions | None = None) -> mujoco.MjModel:
    """The compiled human."""
    return build_spec(options).compile()


def options_for(values: dict[str, float]) -> HumanOptions:
    """Builder options from parameter values: the observable figures shape the body."""
    shape = HumanShape(**{k: float(values[k]) for k in OBSERVABLE if k in values})
    return HumanOptions(shape=shape)


def joint_indices(model: mujoco.MjModel, joints: tuple[str, ...] = JOINTS):
    """(qpos addresses, dof addresses) of `joints`."""
    qadr = np.array([model.joint(j).qposadr[0] for j in joints])
    dadr = np.array([model.joint(j).dofadr[0] for j in joints])
    return qadr, dadr
