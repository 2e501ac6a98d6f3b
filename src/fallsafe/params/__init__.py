"""Named dynamics parameters (observable or hidden), spaces with train/test ranges, and
the one place that applies values to a model."""

from fallsafe.params.apply import apply_to_model, split_by_stage
from fallsafe.params.parameter import (
    REGISTRY,
    Parameter,
    ParameterRange,
    ParameterSpace,
    Stage,
    Target,
    get,
    register,
)

# Parameters every body built by fallsafe understands. Bodies register their own too.
MASS_SCALE = register(
    Parameter(
        "mass_scale", Target.MASS_SCALE, 1.0, "x", (0.3, 3.0), True, "every link's mass and inertia"
    )
)
LENGTH_SCALE = register(
    Parameter(
        "length_scale",
        Target.LENGTH_SCALE,
        1.0,
        "x",
        (0.5, 2.0),
        True,
        "every link's length, through the body builder",
    )
)
JOINT_DAMPING = register(
    Parameter("joint_damping", Target.JOINT_DAMPING, 0.0, "N m s/rad", (0.0, 10.0), False)
)
TORQUE_LIMIT = register(
    Parameter("torque_limit", Target.TORQUE_LIMIT, 35.0, "N m", (1.0, 500.0), False)
)
PD_KP = register(Parameter("pd_kp", Target.PD_KP, 100.0, "N m/rad", (0.0, 2000.0), False))
PD_KD = register(Parameter("pd_kd", Target.PD_KD, 1.0, "N m s/rad", (0.0, 200.0), False))
GROUND_FRICTION = register(
    Parameter("ground_friction", Target.GROUND_FRICTION, 1.0, "", (0.05, 3.0), False)
)
SENSOR_DELAY = register(Parameter("sensor_delay", Target.SENSOR_DELAY, 0.0, "s", (0.0, 0.2), False))

__all__ = [
    "REGISTRY",
    "Parameter",
    "ParameterRange",
    "ParameterSpace",
    "Stage",
    "Target",
    "apply_to_model",
    "get",
    "register",
    "split_by_stage",
]
