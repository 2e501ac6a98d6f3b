"""Named dynamics parameters and parameter spaces with training and testing ranges."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from fallsafe.errors import FallsafeError


class Stage(StrEnum):
    """When a parameter takes effect: building the body, on the compiled model, in the task."""

    BUILD = "build"
    MODEL = "model"
    TASK = "task"


class Target(StrEnum):
    """What a parameter changes. `fallsafe.params.apply` is the one place that applies them."""

    MASS_SCALE = "mass_scale"  # the bodies' mass and inertia, x
    BODY_MASS = "body_mass"  # the bodies' mass in kg (inertia scaled alike)
    LENGTH_SCALE = "length_scale"  # every link length, through the body builder, x
    BODY_DIMENSION = "body_dimension"  # a figure the body builder takes (height, mass, m, kg)
    JOINT_DAMPING = "joint_damping"  # the joints (all hinges if none named), N m s / rad
    JOINT_FRICTION = "joint_friction"  # dry friction of the joints, N m (N for slides)
    TORQUE_LIMIT = "torque_limit"  # every actuated joint, N m
    PD_KP = "pd_kp"  # every PD servo, N m / rad
    PD_KD = "pd_kd"  # every PD servo, N m s / rad
    GROUND_FRICTION = "ground_friction"  # sliding friction of the floor
    FRICTION_SCALE = "friction_scale"  # every geom's sliding friction, x nominal
    SENSOR_DELAY = "sensor_delay"  # observation latency, s
    # MuJoCo's direct soft-contact reference solref = (-stiffness, -damping) of the geoms
    # named (the floor if none), mass-normalised: 1/s^2 and 1/s
    CONTACT_STIFFNESS = "contact_stiffness"
    CONTACT_DAMPING = "contact_damping"

    @property
    def stage(self) -> Stage:
        if self in (Target.LENGTH_SCALE, Target.BODY_DIMENSION):
            return Stage.BUILD
        if self is Target.SENSOR_DELAY:
            return Stage.TASK
        return Stage.MODEL


@dataclass(frozen=True)
class Parameter:
    """One dynamics parameter. Observable ones can be measured on a real system (a mass);
    hidden ones cannot (damping, delay)."""

    name: str
    target: Target
    default: float
    unit: str
    bounds: tuple[float, float]
    observable: bool
    description: str = ""
    #: names of the bodies (mass targets), joints (damping, friction) or servo actuators
    #: (gains) it acts on; empty: every body, every hinge joint or every servo
    selector: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        lo, hi = self.bounds
        if not lo <= self.default <= hi:
            raise ValueError(f"parameter {self.name}: default {self.default} outside {self.bounds}")

    def check(self, value: float) -> float:
        lo, hi = self.bounds
        if not lo <= value <= hi:
            raise FallsafeError(
                f"parameter '{self.name}' = {value} {self.unit}: expected within [{lo}, {hi}]"
            )
        return float(value)


REGISTRY: dict[str, Parameter] = {}


def register(parameter: Parameter) -> Parameter:
    if parameter.name in REGISTRY and REGISTRY[parameter.name] != parameter:
        raise ValueError(f"parameter '{parameter.name}' is already registered differently")
    REGISTRY[parameter.name] = parameter
    return parameter


def get(name: str) -> Parameter:
    try:
        return REGISTRY[name]
    except KeyError:
        raise FallsafeError(f"unknown parameter '{name}'; known: {sorted(REGISTRY)}") from None


@dataclass(frozen=True)
class ParameterRange:
    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if self.low > self.high:
            raise FallsafeError(f"range of '{self.name}': low {self.low} is above high {self.high}")


class ParameterSpace:
    """A set of parameters with a training range and a testing range each.

    A testing range may reach beyond the training range (the thesis's chapter-5 tables).
    The normalised view maps the training range to [-1, 1] for policy inputs.
    """

    def __init__(
        self,
        train: Mapping[str, tuple[float, float]],
        test: Mapping[str, tuple[float, float]] | None = None,
        parameters: Sequence[Parameter] | None = None,
    ):
        """`parameters`: a task's own Parameters, looked up instead of the global REGISTRY
        (tasks whose bodies are not fallsafe's define theirs without registering them)."""
        self._local = None if parameters is None else {p.name: p for p in parameters}
        test = dict(train) if test is None else dict(test)
        if set(test) != set(train):
            raise FallsafeError(
                f"testing ranges name {sorted(test)}, training ranges {sorted(train)}: "
                "expected the same parameters"
            )
        self.parameters: list[Parameter] = [self.get(name) for name in train]
        self.train = {n: ParameterRange(n, *map(float, r)) for n, r in train.items()}
        self.test = {n: ParameterRange(n, *map(float, r)) for n, r in test.items()}
        for ranges in (self.train, self.test):
            for r in ranges.values():
                self.get(r.name).check(r.low)
                self.get(r.name).check(r.high)

    def get(self, name: str) -> Parameter:
        """The Parameter called `name`, from this space's own set or the registry."""
        if self._local is None:
            return get(name)
        try:
            return self._local[name]
        except KeyError:
            raise FallsafeError(
                f"unknown parameter '{name}'; this task knows {sorted(self._local)}"
            ) from None

    def complete(self, values: Mapping[str, float]) -> dict[str, float]:
        """Check `values` (names and bounds) and fill in the defaults of unnamed ones."""
        out = self.defaults()
        for name, value in values.items():
            out[name] = self.get(name).check(value)
        return out

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def subset(self, observable: bool) -> list[str]:
        return [p.name for p in self.parameters if p.observable == observable]

    def sample(self, rng: np.random.Generator, split: str = "train") -> dict[str, float]:
        ranges = self._ranges(split)
        return {n: float(rng.uniform(ranges[n].low, ranges[n].high)) for n in self.names}

    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.parameters}

    def normalise(
        self, values: Mapping[str, float], names: Sequence[str] | None = None, clip: bool = False
    ) -> np.ndarray:
        """`values` of `names` (default all) mapped so each training range is [-1, 1];
        `clip`: values beyond a training range give its edge, -1 or 1 (a policy input it
        learnt, for a value it never saw)."""
        names = self.names if names is None else list(names)
        out = np.empty(len(names))
        for i, n in enumerate(names):
            r = self.train[n]
            half = (r.high - r.low) / 2 or 1.0
            out[i] = (values[n] - (r.low + r.high) / 2) / half
        return np.clip(out, -1.0, 1.0) if clip else out

    def denormalise(self, vector: np.ndarray, names: Sequence[str] | None = None):
        names = self.names if names is None else list(names)
        out = {}
        for x, n in zip(vector, names, strict=True):
            r = self.train[n]
            out[n] = float((r.low + r.high) / 2 + x * (r.high - r.low) / 2)
        return out

    def _ranges(self, split: str) -> dict[str, ParameterRange]:
        if split == "train":
            return self.train
        if split == "test":
            return self.test
        raise FallsafeError(f"split '{split}': expected 'train' or 'test'")
