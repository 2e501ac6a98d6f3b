"""Stepping on the linear inverted pendulum: capture point, where and when to step, and the
swing foot's path.

The LIP's capture point xi = c + cdot / omega (omega = sqrt(g / z0)) is where the COM comes
to rest if the centre of pressure moves there at once. While it stays inside the feet, the
ankles can balance; once it leaves them beyond `trigger_margin`, the stepper lifts a foot
(first the one on the side the capture point has gone, then the feet alternate) and puts
it where the capture point will be when the foot lands: during a swing of T s on the
stance foot p, xi(T) = p + (xi0 - p) e^(omega T). Once the capture point has passed the
foot that stepped, a closing step brings the other foot alongside it. While a foot swings,
`adjust` moves its landing point with the capture point (the push may still be acting),
and `touch_down` ends the swing where the foot has landed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

GRAVITY = 9.81


def capture_point(com_xy: np.ndarray, velocity_xy: np.ndarray, com_height: float) -> np.ndarray:
    return np.asarray(com_xy) + np.asarray(velocity_xy) / np.sqrt(GRAVITY / com_height)


def predicted_capture_point(
    capture: np.ndarray, stance: np.ndarray, com_height: float, seconds: float
) -> np.ndarray:
    """Where the capture point is after `seconds` with the centre of pressure at `stance`."""
    omega = np.sqrt(GRAVITY / com_height)
    return stance + (capture - stance) * np.exp(omega * seconds)


@dataclass
class StepPlan:
    side: int  # index of the swing foot
    start_time: float
    start: np.ndarray  # swing ankle position at lift-off, world
    target: np.ndarray  # swing ankle position at touch-down, world
    closing: bool = False  # a closing step: the trailing foot brought beside the other


@dataclass
class CapturePointStepper:
    """Decides when and where to step; gives the swing ankle's position along the way."""

    com_height: float
    swing_time: float = 0.25
    pressure_reach: float = 0.0
    shift_time: float = 0.0  # the swing foot waits this long after the step is planned
    lift: float = 0.05
    trigger_margin: float = 0.0
    landing_margin: float = 0.03
    max_step: float = 0.3
    min_width: float = 0.12
    max_width: float = 0.2
    close_distance: float = 0.12  # feet this far apart (x) get a closing step
    adjust_until: float = 0.7  # share of the swing during which the landing point follows
    plan: StepPlan | None = None
    steps: list[StepPlan] = field(default_factory=list)

    def outside(self, capture: np.ndarray, foot_points: np.ndarray) -> bool:
        """Whether the capture point has left the box around the feet's toe and heel points."""
        low, high = foot_points.min(axis=0), foot_points.max(axis=0)
        return bool(
            np.any(capture < low - self.trigger_margin)
            or np.any(capture > high + self.trigger_margin)
        )

    def update(
        self,
        time: float,
        capture: np.ndarray,
        feet_centres: np.ndarray,
        feet_points: np.ndarray,
        ankles: np.ndarray,
    ) -> StepPlan | None:
        """Start a step if needed; return the plan while a swing is under way."""
        if self.plan is not None:
            if time - self.plan.start_time >= self.swing_time - 1e-9:  # float-safe
                self.plan = None
            return self.plan
        if not self.outside(capture, feet_points):
            return self._closing_step(time, capture, feet_centres, ankles)
        if self.steps:
            side = 1 - self.steps[-1].side  # the trailing foot: steps alternate
        else:
            # The foot on the side the capture point went (index 0 is the left foot).
            lateral = capture[1] - feet_centres[:, 1].mean()
            side = 0 if lateral > 0 else 1
        seconds = self.shift_time + self.swing_time
        target = self._landing(side, capture, feet_centres, feet_points, ankles, seconds)
        self.plan = StepPlan(side, time + self.shift_time, ankles[side].copy(), target)
        self.steps.append(self.plan)
        return self.plan

    def _landing(
        self,
        side: int,
        capture: np.ndarray,
        feet_centres: np.ndarray,
        feet_points: np.ndarray,
        ankles: np.ndarray,
        seconds: float,
    ) -> np.ndarray:
        """Where the swing ankle of `side` should land for the capture point to be there
        (plus `landing_margin`) when it lands, `seconds` from now, within the step's length
        and width limits."""
        stance = feet_centres[1 - side]
        # Where the stance ankle holds the centre of pressure: `pressure_reach` of the way
        # from the sole's centre to its edge toward the capture point.
        sole = feet_points[2 * (1 - side) : 2 * (1 - side) + 2]
        edge = np.clip(capture, sole.min(axis=0), sole.max(axis=0))
        pressure = stance + self.pressure_reach * (edge - stance)
        landing = predicted_capture_point(capture, pressure, self.com_height, seconds)
        direction = landing - stance
        length = np.linalg.norm(direction)
        if length > 1e-9:
            landing = landing + self.landing_margin * direction / length
        step = np.clip(landing - stance, -self.max_step, self.max_step)
        # Sideways the swing foot stays on its own side, between min and max width.
        sign = 1.0 if side == 0 else -1.0
        step[1] = sign * np.clip(sign * step[1], self.min_width, self.max_width)
        centre_to_ankle = ankles[side, :2] - feet_centres[side]
        target = ankles[side].copy()
        target[:2] = stance + step + centre_to_ankle
        return target

    def adjust(
        self,
        time: float,
        capture: np.ndarray,
        feet_centres: np.ndarray,
        feet_points: np.ndarray,
        ankles: np.ndarray,
    ) -> None:
        """Move the swinging foot's landing point to where the capture point will be when
        it lands, until `adjust_until` of the swing has passed (a closing step keeps its
        place)."""
        plan = self.plan
        if plan is None or plan.closing:
            return
        elapsed = time - plan.start_time
        if elapsed >= self.adjust_until * self.swing_time:
            return
        remaining = self.swing_time - elapsed  # to touch-down, the shift's wait included
        target = self._landing(plan.side, capture, feet_centres, feet_points, ankles, remaining)
        plan.target[:2] = target[:2]

    def touch_down(self, time: float, ankle: np.ndarray) -> None:
        """End the swing now, the foot landed with its ankle at `ankle`."""
        if self.plan is not None:
            self.plan.target = np.asarray(ankle, dtype=float).copy()
            self.plan = None

    def _closing_step(
        self, time: float, capture: np.ndarray, feet_centres: np.ndarray, ankles: np.ndarray
    ) -> StepPlan | None:
        # After a step, bring the trailing foot up beside the one that stepped once the
        # capture point has passed that foot's centre in the step's direction: the ankles
        # balance best side by side, and a leg left far behind cannot reach its foot at
        # standing height.
        if not self.steps:
            return None
        lead = self.steps[-1].side
        side = 1 - lead
        ahead = feet_centres[lead, 0] - feet_centres[side, 0]
        if abs(ahead) < self.close_distance:
            return None
        if (capture[0] - feet_centres[lead, 0]) * np.sign(ahead) < -0.02:
            return None
        target = ankles[side].copy()
        target[0] = ankles[lead, 0]
        self.plan = StepPlan(
            side, time + self.shift_time, ankles[side].copy(), target, closing=True
        )
        self.steps.append(self.plan)
        return self.plan

    def swing_ankle(self, time: float) -> np.ndarray | None:
        """The swing ankle's position now: a half-cosine across, a sine bump up."""
        if self.plan is None:
            return None
        s = float(np.clip((time - self.plan.start_time) / self.swing_time, 0.0, 1.0))
        across = (1 - np.cos(np.pi * s)) / 2
        point = self.plan.start + (self.plan.target - self.plan.start) * across
        point[2] = self.plan.start[2] + self.lift * np.sin(np.pi * s)
        return point

    def reset(self) -> None:
        self.plan = None
        self.steps = []
