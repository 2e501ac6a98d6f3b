"""fallsafe/AssistedWalk-v0: a person walks wearing the hip exoskeleton; the agent is the device.

The human is `HumanWalk`'s, wearing `fallsafe.bodies.exo`'s device, and walks under its
own policy (`human_policy`, the shipped walking policy by default) at every step,
whatever the device does. The agent acting here is the device (thesis 4.3):

- Observation: only what the device's own sensors read, `sensor_delay` late
  (`exo.ExoSensors`): with `sensors='imu'` the pelvis frame's angular acceleration and
  angular velocity (3 + 3), with `'encoders'` the actuated hips' angles and velocities
  (2 + 2 for the 2D device, 4 + 4 for the 3D one), with `'both'` all of them in the
  thesis's order (10 numbers for the 2D device, 14 for the 3D one), with `'state'` chapter
  5's device state: angular velocity, orientation (roll, pitch, yaw), linear acceleration,
  hip angles and velocities (13 numbers for the 2D device, 17 for the 3D one). Scaled by
  `OBSERVATION_SCALE` so that every entry is of order one.
- Action: hip torques in [-1, 1] times `torque_limit` (flexion per side for the 2D
  device; flexion and adduction for the 3D one); the motors saturate at the limit too.
- Reward (thesis): r_walk - 2.0 |v_pelvis - v_ref| - 1.2 |omega_pelvis| - 0.001 |a_e|,
  with r_walk the walking reward without its torque term and a_e the device's torques
  (N m). The thesis writes |v_pelvis|; we penalise the pelvis's velocity away from the
  reference's walking velocity so that walking itself costs nothing. The reward is
  floored at 0 so that falling, which ends the episode, never pays: after 600-1500 N
  pushes that end in a fall the bare sum averaged -0.9 per step (negative on half the
  steps; +5.3 while walking before the push). The reward reads the full state; the
  observation does not.
- Switching (`switch`): 'always' on, 'off' (worn, idle), 'push' (on from the first
  push's onset, or `switch_delay` s after it: a push detector of that latency), or
  'predictor': a `FallPredictor` on the same sensor readings (the shipped
  `assist/both-2d` for the default design) turns the device on when it predicts a fall,
  and off once it has predicted none for `steady_seconds` (about a gait cycle, 1.0 s).
- `skip_idle`: while the device is off the environment steps the human alone, so every
  step the agent sees is one where its torques act (training: the walk before the push
  would otherwise fill half of PPO's batch with actions that do nothing). The skipped
  steps' rewards are added to the step that led to them.
- `action_repeat`: the device's controller runs every `action_repeat` control steps
  (20 ms each), holding its torques in between; a step's reward is the held steps' sum.
- `switch_clock`: the observation ends with the seconds since the device switched on
  (over 2 s, capped at 1; 0 while off), which the device's controller knows.
- `plan_pieces`: instead of deciding its torques as it goes, the device chooses, each time
  it switches on, one torque plan of `plan_pieces` pieces of `action_repeat` control steps
  (the action: `plan_pieces` x hips numbers, piece by piece), plays it in that step, and is
  idle after it until it switches on again; a step where no plan is due is one idle
  control step, whatever the action. A plan stops early where the device switches off or
  on again. With `skip_idle` every step is one plan and covers the walk up to the next
  switch-on (one decision per switch-on: a contextual bandit). A plan's reward is divided
  by the control steps left in the episode when it began: with `skip_idle` and one
  switch-on, the walk's mean reward over the rest of the episode (0 after a fall), of
  order one whenever the push came (PPO clips the joint gradient, which a large value
  loss would fill).

Episodes start at the reference's phase 0 (a left heel strike) unless `random_phase`: the
human policy's steadiest start. Pushes, the fall and the gait clock are HumanWalk's, so
`fallsafe evaluate region` works here as on the human alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, Protocol

import gymnasium as gym
import numpy as np

from fallsafe.bodies import exo
from fallsafe.errors import FallsafeError
from fallsafe.sim.sensors import DelayedSensor, roll_pitch_yaw
from fallsafe.tasks.human_walk import WEIGHTS, HumanWalk

SENSORS = ("imu", "encoders", "both", "state")
SWITCHES = ("always", "off", "push", "predictor")
OBSERVATION_SCALE = {
    "angular_acceleration": 0.05,
    "angular_velocity": 0.5,
    "hip_angle": 1.0,
    "hip_velocity": 0.1,
    "orientation": 1.0,
    "linear_acceleration": 0.1,
}
REWARD_WEIGHTS = {"pelvis_velocity": 2.0, "pelvis_angular_velocity": 1.2, "torque": 0.001}
STEADY_SECONDS = 1.0
CLOCK_SECONDS = 2.0  # switch_clock: the span of the device's clock input
CRITIC_PUSH_SCALE = 1000.0  # N: a push's force in the critic state, of order one
IDLE_WALKS = 20  # skip_idle: walks tried at reset before giving up on the device switching on
SHIPPED_DESIGN = ("both", "2d")
SHIPPED_PREDICTOR = "assist/both-2d"


class Controller(Protocol):
    def act(self, observation: np.ndarray) -> np.ndarray: ...


class Predictor(Protocol):
    def reset(self) -> None: ...

    def update(self, reading: np.ndarray) -> bool: ...


def sensor_layout(sensors: str, actuation: str) -> dict[str, slice]:
    """Where each reading lies in the device's observation for a design."""
    if sensors not in SENSORS:
        raise FallsafeError(f"sensors '{sensors}': expected one of {', '.join(SENSORS)}")
    if actuation not in ("2d", "3d"):
        raise FallsafeError(f"actuation '{actuation}': expected '2d' or '3d'")
    hips = len(exo.actuated_joints(actuation))
    parts: list[tuple[str, int]] = []
    if sensors == "state":  # chapter 5's device state
        parts += [("angular_velocity", 3), ("orientation", 3), ("linear_acceleration", 3)]
    if sensors in ("imu", "both"):
        parts += [("angular_acceleration", 3), ("angular_velocity", 3)]
    if sensors in ("encoders", "both", "state"):
        parts += [("hip_angle", hips), ("hip_velocity", hips)]
    layout, start = {}, 0
    for name, size in parts:
        layout[name] = slice(start, start + size)
        start += size
    return layout


def load_human(path: str | Path | None) -> tuple[Controller, dict[str, Any]]:
    """The walking policy at `path` (default: the shipped `walking/human`) and the task
    options its observation was trained with."""
    from fallsafe.evaluate.gait import observation_options
    from fallsafe.learn.policy import load_policy
    from fallsafe.policies import shipped

    folder = Path(path) if path is not None else shipped("walking/human")
    return load_policy(folder), observation_options(str(folder))


class AssistedWalk(HumanWalk):
    def __init__(
        self,
        human_policy: str | Path | None = None,
        human: Controller | None = None,
        human_options: Mapping[str, Any] | None = None,
        actuation: Literal["2d", "3d"] = "2d",
        sensors: Literal["imu", "encoders", "both", "state"] = "both",
        torque_limit: float = exo.TORQUE_LIMIT,
        sensor_delay: float = 0.04,
        device_mass: float = exo.DEVICE_MASS,
        switch: str = "always",
        switch_delay: float = 0.0,
        predictor: Predictor | str | Path | None = None,
        steady_seconds: float = STEADY_SECONDS,
        push_max: float = 800.0,
        push_min: float = 0.0,
        push_sector_deg: tuple[float, float] = (0.0, 360.0),
        episode_seconds: float = 5.0,
        random_phase: bool = False,
        skip_idle: bool = False,
        action_repeat: int = 1,
        switch_clock: bool = False,
        plan_pieces: int = 0,
        **walk_kwargs: Any,
    ):
        """`human` (a controller with `act`) walks the person; without it `human_policy`
        is loaded (the shipped walking policy by default), with the observation options
        of its manifest. `walk_kwargs` go to `HumanWalk` (params, init_noise, ...)."""
        if switch not in SWITCHES:
            raise FallsafeError(f"switch '{switch}': expected one of {', '.join(SWITCHES)}")
        if not 0.0 <= sensor_delay <= 0.5:
            raise FallsafeError(f"sensor_delay {sensor_delay} s: expected within [0, 0.5]")
        if not 0.0 <= switch_delay <= 1.0:
            raise FallsafeError(f"switch_delay {switch_delay} s: expected within [0, 1]")
        self.switch_delay = float(switch_delay)
        if not 0.0 < steady_seconds < 60.0:
            raise FallsafeError(f"steady_seconds {steady_seconds}: expected within (0, 60)")
        self.layout = sensor_layout(sensors, actuation)
        if human is None:
            human, options = load_human(human_policy)
            human_options = {**options, **(human_options or {})}
        self.human = human
        self.actuation = actuation
        self.sensors = sensors
        self.device_torque_limit = float(torque_limit)
        self.switch = switch
        if not 1 <= int(action_repeat) <= 50 or int(action_repeat) != action_repeat:
            raise FallsafeError(f"action_repeat {action_repeat}: expected an integer in 1-50")
        self.action_repeat = int(action_repeat)
        self.switch_clock = bool(switch_clock)
        if not 0 <= int(plan_pieces) <= 50 or int(plan_pieces) != plan_pieces:
            raise FallsafeError(f"plan_pieces {plan_pieces}: expected an integer in 0-50")
        self.plan_pieces = int(plan_pieces)
        self.plan_due = False
        if skip_idle and switch == "off":
            raise FallsafeError("skip_idle with switch 'off': the device never acts")
        self.skip_idle = bool(skip_idle)
        self.steady_seconds = float(steady_seconds)
        if switch == "predictor":
            if predictor is None and (sensors, actuation) == SHIPPED_DESIGN:
                from fallsafe.policies import shipped

                predictor = shipped(SHIPPED_PREDICTOR)
            if predictor is None:
                raise FallsafeError(
                    f"switch 'predictor' needs a predictor (a folder or an object); only the "
                    f"{'-'.join(SHIPPED_DESIGN)} design has a shipped one"
                )
            if isinstance(predictor, str | Path):
                from fallsafe.methods.assist.predictor import FallPredictor

                predictor = FallPredictor.load(predictor)
                size = self.layout[list(self.layout)[-1]].stop * predictor.history
                if predictor.features != size:
                    raise FallsafeError(
                        f"fall predictor takes {predictor.features} features; the "
                        f"{sensors}-{actuation} design reads {size} ({predictor.history} "
                        "readings): train one for this design"
                    )
        # Only the predictor switch reads one: a predictor given beside another switch is unused.
        self.predictor = predictor if switch == "predictor" else None
        self.device_sensors = exo.ExoSensors(delay=sensor_delay)
        self.human_sensor = DelayedSensor()
        device = exo.ExoOptions(actuation, torque_limit, device_mass)
        super().__init__(
            push_max=push_max,
            push_min=push_min,
            push_sector_deg=push_sector_deg,
            episode_seconds=episode_seconds,
            device=device,
            random_phase=random_phase,
            **{**dict(human_options or {}), **walk_kwargs},
        )
        self.human_observation_space = self.observation_space
        size = self.layout[list(self.layout)[-1]].stop + int(self.switch_clock)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,))
        hips = len(exo.actuated_joints(actuation))
        self.hips = hips
        size = hips * max(1, self.plan_pieces)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (size,), dtype=np.float32)
        self.device_on = False
        self.last_torque = np.zeros(hips)
        size = self.human_observation_space.shape[0] + 3 + len(self.space.names)
        self.critic_observation_space = gym.spaces.Box(-np.inf, np.inf, (size,))

    # --- parameters ---------------------------------------------------------------------
    def set_params(self, values: Mapping[str, float]) -> None:
        super().set_params(values)
        # The human's latency applies to what the human policy sees; the device's sensors
        # have their own (ExoSensors), so the returned observation is not delayed again.
        self.human_sensor.delay = self.sensor.delay
        self.sensor.delay = 0.0

    def _bind(self) -> None:
        super()._bind()
        self.motors = exo.motor_ids(self.model, self.actuation)
        hinges = self.device_sensors.joints
        self.encoder_index = np.array(
            [hinges.index(j) for j in exo.actuated_joints(self.actuation)]
        )

    # --- episode ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self._reset_walk(seed, options)
        falls = 0
        for _ in range(IDLE_WALKS if self.skip_idle else 0):
            obs, _, terminated, truncated, info = self._step_idle(obs, info)
            if not (terminated or truncated):
                return obs, info
            falls += terminated
            obs, info = self._reset_walk(None, options)  # over before the device came on
        if self.skip_idle:
            person = ", ".join(f"{k} {v:.3g}" for k, v in sorted(self.params.items()))
            raise FallsafeError(
                f"the device did not switch on ('{self.switch}') in {IDLE_WALKS} walks: "
                f"the walks ended first ({falls} in a fall); the walking policy cannot walk "
                f"this person ({person})"
            )
        return obs, info

    def _reset_walk(self, seed: int | None, options: dict | None):
        self.device_sensors.reset(seed)
        self.human_sensor.reset()
        self.device_on = self.switch == "always"
        self.last_prediction_time = -np.inf
        self.switched: list[tuple[float, bool]] = []  # (time, on) at every switch
        self.last_torque = np.zeros(self.hips)
        self.plan_due = self.device_on
        if self.predictor is not None:
            self.predictor.reset()
        return super().reset(seed=seed, options=options)

    def step(self, action: np.ndarray):
        planning = bool(self.plan_pieces) and self._decides()
        if self.plan_pieces and not planning:
            pieces = np.zeros((1, self.hips))  # no plan due: one idle control step
            repeat = 1
        elif planning:
            action = np.asarray(action, dtype=float)
            if action.size != self.plan_pieces * self.hips:
                raise FallsafeError(
                    f"action of {action.size} numbers: a plan is plan_pieces x hips = "
                    f"{self.plan_pieces} x {self.hips}"
                )
            pieces = action.reshape(self.plan_pieces, self.hips)
            repeat, self.plan_due = self.action_repeat, False
        else:
            pieces, repeat = np.asarray(action, dtype=float)[None], self.action_repeat
        steps_left = max(1.0, (self.episode_seconds - float(self.data.time)) / self.dt)
        reward, over = 0.0, False
        for piece in pieces:  # each piece held `repeat` steps, rewards summed
            for _ in range(repeat):
                obs, r, terminated, truncated, info = super().step(piece)
                reward += r
                # a plan ends with the episode, or where the device switches off or on again
                over = terminated or truncated or (planning and not self._plays())
                if over:
                    break
            if over:
                break
        if self.skip_idle and not (terminated or truncated):
            obs, skipped, terminated, truncated, info = self._step_idle(obs, info)
            reward += skipped
        if planning:  # a plan's reward: the walk's mean over the rest of the episode
            reward /= steps_left
        return obs, reward, terminated, truncated, info

    def _plays(self) -> bool:
        """Whether a plan being played goes on: the device is still on and no new plan is due."""
        return self.device_on and not self.plan_due

    def _decides(self) -> bool:
        """Whether the device's next action acts: it is on and, with plans, one is due."""
        return self.device_on and (self.plan_due or not self.plan_pieces)

    def _step_idle(self, obs: np.ndarray, info: dict[str, Any]):
        """Step with the device idle until its next action acts (`_decides`) or the
        episode ends; returns step()'s five values, the reward summed over the idle steps."""
        total, idle = 0.0, np.zeros(self.hips)
        terminated = truncated = False
        while not self._decides() and not (terminated or truncated):
            obs, reward, terminated, truncated, info = super().step(idle)
            total += reward
        return obs, total, terminated, truncated, info

    def observe(self) -> np.ndarray:
        self.human_observation = self.human_sensor.observe(self.data.time, super().observe())
        reading = self.device_sensors.read(self.model, self.data)
        parts = []
        for name in self.layout:
            value = reading[self.device_sensors.layout[name]]
            if name in ("hip_angle", "hip_velocity"):
                value = value[self.encoder_index]
            elif name == "orientation":  # the IMU's quaternion as roll, pitch and yaw
                value = roll_pitch_yaw(value)
            parts.append(OBSERVATION_SCALE[name] * value)
        observation = np.concatenate(parts)
        self._update_switch(observation)  # the predictor reads the sensors only
        if self.switch_clock:
            observation = np.append(observation, self._clock())
        return observation

    def _clock(self) -> float:
        """Seconds since the device last switched on, over CLOCK_SECONDS and capped at 1;
        0 while it is off."""
        if not self.device_on:
            return 0.0
        since = max((t for t, on in self.switched if on), default=0.0)
        return min(1.0, (float(self.data.time) - since) / CLOCK_SECONDS)

    def _update_switch(self, observation: np.ndarray) -> None:
        t = float(self.data.time)
        if self.switch == "push":
            on = any(t >= p.onset + self.switch_delay - 1e-9 for p in self.pushes)
        elif self.switch == "predictor":
            if self.predictor.update(observation):
                self.last_prediction_time = t
            on = t - self.last_prediction_time < self.steady_seconds
        else:
            on = self.switch == "always"
        if on != self.device_on:
            self.switched.append((t, on))
            self.plan_due = on
        self.device_on = on

    # --- step ---------------------------------------------------------------------------
    def set_control(self, action: np.ndarray) -> None:
        super().set_control(np.asarray(self.human.act(self.human_observation), dtype=float))
        torque = np.zeros(len(self.motors))
        if self.device_on:
            torque = self.device_torque_limit * np.clip(action, -1.0, 1.0)
        self.data.ctrl[self.motors] = torque
        self.last_torque = torque

    def reward(self) -> float:
        terms = self.reward_terms()
        walk = sum(WEIGHTS[k] * v for k, v in terms.items() if k != "torque")
        d = self.data
        rot = d.xmat[self.pelvis].reshape(3, 3)
        omega = rot @ d.qvel[3:6]  # the free joint's angular velocity is local
        vx, vy, vz = (self._heading_now @ d.qvel[0:3]).tolist()  # observe()'s heading
        v_error = math.sqrt((vx - self.gait.speed) ** 2 + vy**2 + vz**2)
        w = REWARD_WEIGHTS
        reward = (
            walk
            - w["pelvis_velocity"] * v_error
            - w["pelvis_angular_velocity"] * math.sqrt(float(omega @ omega))
            - w["torque"] * float(np.abs(self.last_torque).sum())
        )
        return float(max(0.0, reward))

    def critic_state(self) -> np.ndarray:
        """What a critic may read in training beyond the device's sensors (never the
        policy: `fallsafe.learn.critic_state`): the person's walking state now, undelayed
        (HumanWalk's observation: joint angles and velocities, COM velocity, gait phase,
        pelvis tilt and height, ...); the latest push begun, its force in the heading frame
        over `CRITIC_PUSH_SCALE` and its seconds since onset over `CLOCK_SECONDS` (capped
        at 1; zeros before any push); every parameter of the person, normalised."""
        walk = HumanWalk.observe(self)  # first: it updates the heading frame
        t = float(self.data.time)
        begun = [p for p in getattr(self, "pushes", []) if p.onset <= t + 1e-9]
        push = np.zeros(3)
        if begun:
            latest = max(begun, key=lambda p: p.onset)
            push[:2] = (self._heading_now @ latest.force)[:2] / CRITIC_PUSH_SCALE
            push[2] = min(1.0, (t - latest.onset) / CLOCK_SECONDS)
        person = self.space.normalise(self.space.complete(self.params))
        return np.concatenate([walk, push, person]).astype(np.float32)

    def _info(self) -> dict[str, Any]:
        return {**super()._info(), "device_on": self.device_on}
