"""A push: an external force parallel to the ground on one body, for a while."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from fallsafe.errors import FallsafeError


@dataclass(frozen=True)
class Push:
    """A horizontal force on `body`.

    `direction` is the angle of the force in radians (0 pushes the agent forward, +x;
    pi/2 to its left, +y). `onset` is the simulation time at which it starts, s. `point`
    is where it acts, in the body's frame (None: at the body's centre of mass).
    """

    body: str
    direction: float
    magnitude: float
    duration: float
    onset: float = 0.0
    point: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.magnitude < 0:
            raise FallsafeError(f"push magnitude {self.magnitude} N: expected >= 0")
        if self.duration <= 0:
            raise FallsafeError(f"push duration {self.duration} s: expected > 0")

    @property
    def force(self) -> np.ndarray:
        """The force vector in the world frame, N."""
        return self.magnitude * np.array([np.cos(self.direction), np.sin(self.direction), 0.0])

    @property
    def impulse(self) -> float:
        """Magnitude of the impulse, N s."""
        return self.magnitude * self.duration

    @property
    def end(self) -> float:
        return self.onset + self.duration

    def delta_v(self, total_mass: float) -> float:
        """The whole-body velocity change the push gives, m/s."""
        return self.impulse / total_mass

    def is_active(self, time: float) -> bool:
        # Half-open [onset, end): a step that starts at `end` is already free of the push.
        return self.onset - 1e-9 <= time < self.end - 1e-9

    def body_id(self, model: mujoco.MjModel) -> int:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.body)
        if bid < 0:
            names = [model.body(i).name for i in range(1, model.nbody)]
            raise FallsafeError(f"push body '{self.body}' is not in the model; bodies: {names}")
        return bid

    def wrench(self, model: mujoco.MjModel, data: mujoco.MjData) -> tuple[int, np.ndarray]:
        """The body id and the 6-vector (force, torque about the body's COM) for xfrc_applied."""
        bid = self.body_id(model)
        wrench = np.zeros(6)
        wrench[:3] = self.force
        if self.point is not None:
            point = data.xpos[bid] + data.xmat[bid].reshape(3, 3) @ np.asarray(self.point)
            wrench[3:] = np.cross(point - data.xipos[bid], self.force)
        return bid, wrench
