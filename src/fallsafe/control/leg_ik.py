"""Analytic inverse kinematics of a 3-hinge quadruped leg (abduction, hip, knee).

The leg hangs from its abduction axis (x), with the thigh `offset` m outboard of it
(+y for a left leg), the thigh and calf of lengths `l1`, `l2` along -z at zero angles, and
the hip and knee turning about y. Foot positions are in the torso's frame, relative to the
abduction joint. The knee bends one way only (negative angles, calf folded forward).
`side` may be an array, one entry per leg: then one call solves every leg at once (feet
of shape (..., legs, 3)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)  # `side` may be an array: no value equality
class Leg:
    """A leg's figures: lateral thigh offset and link lengths (m), side +1 left / -1 right
    (or an array of sides: legs alike but for their side, solved together)."""

    offset: float
    l1: float
    l2: float
    side: float | np.ndarray

    def forward(self, q: np.ndarray) -> np.ndarray:
        """Foot position (..., 3) of joint angles q (..., 3) = (abduction, hip, knee)."""
        q = np.asarray(q, dtype=float)
        a, h, k = q[..., 0], q[..., 1], q[..., 2]
        x = -self.l1 * np.sin(h) - self.l2 * np.sin(h + k)
        z_leg = -self.l1 * np.cos(h) - self.l2 * np.cos(h + k)
        y_leg = np.broadcast_to(self.side * self.offset, x.shape)
        # Turn the leg's plane about x by the abduction angle.
        y = y_leg * np.cos(a) - z_leg * np.sin(a)
        z = y_leg * np.sin(a) + z_leg * np.cos(a)
        return np.stack([x, y, z], axis=-1)

    def inverse(self, foot: np.ndarray) -> np.ndarray:
        """Joint angles (..., 3) that put the foot at `foot` (..., 3). A target out of reach
        gets the nearest reachable point along the same direction."""
        foot = np.asarray(foot, dtype=float)
        x, y, z = foot[..., 0], foot[..., 1], foot[..., 2]
        d = self.side * self.offset
        # In the leg's plane the foot lies at depth z_leg below the thigh's axis.
        yz2 = np.maximum(y * y + z * z, d * d + 1e-12)
        z_leg = -np.sqrt(yz2 - d * d)
        abduction = np.arctan2(z, y) - np.arctan2(z_leg, d)
        abduction = (abduction + np.pi) % (2 * np.pi) - np.pi
        reach = np.hypot(x, z_leg)
        longest, shortest = self.l1 + self.l2, abs(self.l1 - self.l2) + 1e-9
        scale = np.clip(reach, shortest, longest - 1e-9) / np.maximum(reach, 1e-12)
        x, z_leg, reach = x * scale, z_leg * scale, reach * scale
        cos_knee = (reach**2 - self.l1**2 - self.l2**2) / (2 * self.l1 * self.l2)
        knee = -np.arccos(np.clip(cos_knee, -1.0, 1.0))
        # Angle of the foot from straight down, less the knee's share of it.
        hip = np.arctan2(-x, -z_leg) - np.arctan2(
            self.l2 * np.sin(knee), self.l1 + self.l2 * np.cos(knee)
        )
        return np.stack([abduction, hip, knee], axis=-1)
