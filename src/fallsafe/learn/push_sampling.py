"""Push samplers for training: uniform over a range, or adaptive near the region's boundary.

A task asks `sample(rng)` for each episode's push (direction in radians, magnitude in N)
and reports `record(direction, success)` when the episode ends; the trainer calls
`end_iteration()` after each policy update. Any task with pushes can train with them.

Adaptive sampling (Kumar et al., thesis 3.2): the region of attraction is a polygon of M
magnitudes f at M evenly spaced directions over the sampled sector, initialised to a
constant. An episode's direction is uniform over the sector, its magnitude uniform in
[k_l f(theta), k_u f(theta)], with f(theta) the polygon's radius along theta. Successes are
counted per nearest vertex; every K iterations each vertex with episodes is scaled by

    f_alpha(s) = 1 + alpha (s - s*) / (1 - s*)   if s >= s*   (grows, up to 1 + alpha)
    f_alpha(s) = 1 - alpha (s* - s) / s*         if s <  s*   (shrinks, down to 1 - alpha)

where s is its success rate over those K iterations, s* = 0.9 and alpha = 0.2, and kept
within the problem's magnitude range.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class UniformPushSampler:
    """Direction uniform in [direction_low, direction_high], magnitude in [low, high]."""

    magnitude_low: float
    magnitude_high: float
    direction_low: float = -np.pi
    direction_high: float = np.pi

    def sample(self, rng: np.random.Generator) -> tuple[float, float]:
        direction = rng.uniform(self.direction_low, self.direction_high)
        return float(direction), float(rng.uniform(self.magnitude_low, self.magnitude_high))

    def record(self, direction: float, success: bool) -> None:
        pass

    def end_iteration(self) -> None:
        pass

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass


def f_alpha(success_rate: float, target: float = 0.9, alpha: float = 0.2) -> float:
    """The vertex scale for a success rate: grows above `target`, shrinks below."""
    if success_rate >= target:
        return 1.0 + alpha * (success_rate - target) / (1.0 - target)
    return 1.0 - alpha * (target - success_rate) / target


@dataclass
class AdaptivePushSampler:
    """The adaptive region-of-attraction sampler; `history` holds the polygon per update."""

    vertices: int
    initial: float
    magnitude_low: float
    magnitude_high: float
    k_low: float
    k_high: float
    update_every: int = 4
    direction_low: float = -np.pi
    direction_high: float = np.pi
    target: float = 0.9
    alpha: float = 0.2
    radii: np.ndarray = field(init=False)
    history: list[list[float]] = field(init=False)
    _wins: np.ndarray = field(init=False)
    _tries: np.ndarray = field(init=False)
    _iterations: int = field(init=False, default=0)
    _lock: threading.Lock = field(init=False, default_factory=threading.Lock, repr=False)

    def __post_init__(self) -> None:
        if self.vertices < 1:
            raise ValueError(f"vertices {self.vertices}: expected >= 1")
        self.radii = np.full(self.vertices, float(self.initial))
        self.history = [self.radii.tolist()]
        self._wins = np.zeros(self.vertices)
        self._tries = np.zeros(self.vertices)

    @property
    def full_circle(self) -> bool:
        return np.isclose(self.direction_high - self.direction_low, 2 * np.pi)

    @property
    def directions(self) -> np.ndarray:
        """The vertices' directions, evenly spaced over the sector (radians)."""
        if self.full_circle:  # 0 (forward), 2 pi / M, ... as the region evaluator's
            return 2 * np.pi * np.arange(self.vertices) / self.vertices
        if self.vertices == 1:
            return np.array([(self.direction_low + self.direction_high) / 2])
        return np.linspace(self.direction_low, self.direction_high, self.vertices)

    def radius(self, direction: float) -> float:
        """The polygon's radius along `direction`: where the ray meets the edge between the
        two neighbouring vertices."""
        angles, radii = self.directions, self.radii
        if self.vertices == 1:
            return float(radii[0])
        if self.full_circle:
            rel = (direction - angles[0]) % (2 * np.pi)
            step = 2 * np.pi / self.vertices
            i = int(rel // step) % self.vertices
            j = (i + 1) % self.vertices
            a0, a1 = angles[0] + i * step, angles[0] + (i + 1) * step
            direction = angles[0] + rel
        else:
            i = int(np.clip(np.searchsorted(angles, direction) - 1, 0, self.vertices - 2))
            j = i + 1
            a0, a1 = angles[i], angles[j]
        p0 = radii[i] * np.array([np.cos(a0), np.sin(a0)])
        p1 = radii[j] * np.array([np.cos(a1), np.sin(a1)])
        d = np.array([np.cos(direction), np.sin(direction)])
        # Solve t d = p0 + s (p1 - p0) for t, the distance along the ray.
        M = np.column_stack([d, p0 - p1])
        if abs(np.linalg.det(M)) < 1e-12:
            return float(max(radii[i], radii[j]))
        t, _ = np.linalg.solve(M, p0)
        return float(t)

    def nearest_vertex(self, direction: float) -> int:
        diff = np.angle(np.exp(1j * (self.directions - direction)))
        return int(np.argmin(np.abs(diff)))

    def sample(self, rng: np.random.Generator) -> tuple[float, float]:
        direction = float(rng.uniform(self.direction_low, self.direction_high))
        f = self.radius(direction)
        low = np.clip(self.k_low * f, self.magnitude_low, self.magnitude_high)
        high = np.clip(self.k_high * f, self.magnitude_low, self.magnitude_high)
        return direction, float(rng.uniform(low, high))

    def record(self, direction: float, success: bool) -> None:
        with self._lock:  # tasks stepped in threads report concurrently
            v = self.nearest_vertex(direction)
            self._tries[v] += 1
            self._wins[v] += bool(success)

    def end_iteration(self) -> None:
        self._iterations += 1
        if self._iterations % self.update_every:
            return
        with self._lock:
            tried = self._tries > 0
            rates = np.divide(self._wins, self._tries, out=np.zeros(self.vertices), where=tried)
            for v in np.flatnonzero(tried):
                self.radii[v] *= f_alpha(rates[v], self.target, self.alpha)
            np.clip(self.radii, self.magnitude_low, self.magnitude_high, out=self.radii)
            self._wins[:] = 0
            self._tries[:] = 0
            self.history.append(self.radii.tolist())

    def state_dict(self) -> dict[str, Any]:
        return {
            "radii": self.radii.tolist(),
            "history": self.history,
            "wins": self._wins.tolist(),
            "tries": self._tries.tolist(),
            "iterations": self._iterations,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.radii = np.asarray(state["radii"], dtype=float)
        self.history = [list(h) for h in state["history"]]
        self._wins = np.asarray(state["wins"], dtype=float)
        self._tries = np.asarray(state["tries"], dtype=float)
        self._iterations = int(state["iterations"])
