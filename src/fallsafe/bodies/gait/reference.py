"""A reference gait: joint angles of the human over one walking cycle, by phase.

Phase runs over [0, 1) from the left heel strike. Angles follow `fallsafe.bodies.human`'s
joint names and signs; joints a table does not name hold 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from fallsafe.bodies.human import JOINTS
from fallsafe.errors import FallsafeError


@dataclass(frozen=True)
class ReferenceGait:
    """Joint angles (rad) at evenly spaced phases of one cycle, interpolated periodically."""

    joints: tuple[str, ...]
    angles: np.ndarray  # (samples, joints), rad; row k at phase k / samples
    period: float  # s, one full cycle (two steps)
    speed: float  # m/s, walking speed of the source
    source: str = ""
    toe_off: float = 0.62  # phase of the left toe-off (normative: about 60-62% of a cycle)

    def __post_init__(self) -> None:
        angles = np.asarray(self.angles, dtype=float)
        if angles.ndim != 2 or angles.shape[1] != len(self.joints) or len(angles) < 4:
            raise FallsafeError(
                f"reference gait '{self.source}': angles of shape {angles.shape}, expected "
                f"(at least 4 samples, {len(self.joints)} joints)"
            )
        unknown = sorted(set(self.joints) - set(JOINTS))
        if unknown:
            raise FallsafeError(
                f"reference gait '{self.source}' names joints {unknown} the human does not "
                f"have; expected names from {list(JOINTS)}"
            )
        if not np.isfinite(angles).all():
            raise FallsafeError(f"reference gait '{self.source}': angles must be finite")
        if not 0.0 < self.toe_off < 1.0:
            raise FallsafeError(
                f"reference gait '{self.source}': toe_off {self.toe_off}, expected in (0, 1)"
            )
        if self.period <= 0 or self.speed < 0:
            raise FallsafeError(
                f"reference gait '{self.source}': period {self.period} s and speed "
                f"{self.speed} m/s: expected period > 0 and speed >= 0"
            )
        object.__setattr__(self, "angles", angles)
        object.__setattr__(self, "_tables", {})  # joint order -> table, built once each

    @property
    def samples(self) -> int:
        return len(self.angles)

    def swing_phase(self, fraction: float) -> float:
        """The cycle phase at `fraction` (0-1) of the left leg's swing (toe-off to strike)."""
        if not 0.0 <= fraction <= 1.0:
            raise FallsafeError(f"swing fraction {fraction}: expected within [0, 1]")
        return self.toe_off + fraction * (1.0 - self.toe_off)

    @property
    def stride_length(self) -> float:
        """Distance covered in one cycle, m."""
        return self.speed * self.period

    def pose(self, phase: float | np.ndarray, joints: tuple[str, ...] = JOINTS) -> np.ndarray:
        """Angles of `joints` at `phase` (scalar or array; wraps), linearly interpolated."""
        table = self._table(joints)
        if isinstance(phase, float):  # a task's every step: the same arithmetic, no arrays
            x = (phase % 1.0) * self.samples
            lo = math.floor(x) % self.samples
            w = x - math.floor(x)
            return (1 - w) * table[lo] + w * table[(lo + 1) % self.samples]
        x = (np.asarray(phase, dtype=float) % 1.0) * self.samples
        lo = np.floor(x).astype(int) % self.samples
        hi = (lo + 1) % self.samples
        w = (x - np.floor(x))[..., None]
        return (1 - w) * table[lo] + w * table[hi]

    def velocity(self, phase: float | np.ndarray, joints: tuple[str, ...] = JOINTS) -> np.ndarray:
        """Joint angular velocities (rad/s) at `phase`: the table's slope over the period."""
        table = self._table(joints)
        x = (np.asarray(phase, dtype=float) % 1.0) * self.samples
        lo = np.floor(x).astype(int) % self.samples
        hi = (lo + 1) % self.samples
        return (table[hi] - table[lo]) * self.samples / self.period

    def resampled(self, samples: int = 51) -> np.ndarray:
        """The angles of this table's joints at `samples` evenly spaced phases."""
        return self.pose(np.arange(samples) / samples, self.joints)

    def _table(self, joints: tuple[str, ...]) -> np.ndarray:
        table = self._tables.get(joints)
        if table is None:
            index = {j: i for i, j in enumerate(self.joints)}
            table = np.zeros((self.samples, len(joints)))
            for k, joint in enumerate(joints):
                if joint in index:
                    table[:, k] = self.angles[:, index[joint]]
            table.setflags(write=False)
            self._tables[joints] = table
        return table


def normative_curves() -> ReferenceGait:
    """Winter's hip and knee flexion over a stride (`normative_gait_winter.csv`), named as
    the left leg's joints so they compare with a left-leg cycle."""
    from fallsafe.bodies.gait.loaders import load_csv

    path = resources.files("fallsafe.bodies.gait") / "normative_gait_winter.csv"
    with resources.as_file(path) as file:
        return load_csv(file, rename={"hip_flexion": "left_hip_flexion", "knee": "left_knee"})


def default_gait() -> ReferenceGait:
    """The embedded reference cycle (`reference_gait.csv`, derived by
    `scripts/derive_reference_gait.py`; its header names the sources and licences)."""
    from fallsafe.bodies.gait.loaders import load_csv

    path = resources.files("fallsafe.bodies.gait") / "reference_gait.csv"
    with resources.as_file(path) as file:
        return load_csv(file)
