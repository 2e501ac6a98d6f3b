"""fallsafe/AssistiveTransfer-v0: one exoskeleton recovery policy for many people (thesis
chapter 5's assistive device), the task that error-aware policies, domain randomisation
and the universal policy are compared on.

It is `AssistedWalk` with chapter 5's design and the people as its parameters:

- The person: the human's nine parameters (`human.parameter_space()`, a `PeopleSpace`):
  observable mu = mass, height, leg length, foot length; hidden nu = joint damping,
  maximum torque, PD gains, sensing delay; training and testing ranges as the thesis's.
  One walking policy walks every person, given their figures as in its training: by
  default the shipped `walking/people`, trained on people drawn with their hidden
  dynamics from the training and testing ranges together.
- Observation: the device's 17-number state (`sensors='state'`, 3D device): angular
  velocity, orientation (roll, pitch, yaw), linear acceleration, four hip angles and
  four hip velocities, `sensor_delay` late; then the parameters `observed` (normalised
  so that their training range is [-1, 1], and clipped to it) for the policies that are
  given them. The testing people's mass and leg length reach beyond training; a policy
  is told the nearest value it learnt on.
- Action: 4 hip torques (flexion and adduction per side); reward R_exo (AssistedWalk's).
- Episodes: one 50 ms pelvis push per episode from any direction, 0-`push_max` N; the
  device acts from the push (`switch='push'`) and the steps before it are skipped
  (`skip_idle`), as the recovery policy trains.

`restore_state` starts the device from a recorded state (for the error function's
rollouts): the device on, the sensors' histories holding only that state's reading.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from fallsafe.bodies import human
from fallsafe.params import ParameterSpace
from fallsafe.tasks.assisted_walk import AssistedWalk

PEOPLE_WALKER = "walking/people"  # the shipped walker that walks the study's people


class AssistiveTransfer(AssistedWalk):
    def __init__(
        self,
        observed: Sequence[str] | None = None,
        clip_observed: bool = True,
        human_policy: str | Path | None = None,
        actuation: str = "3d",
        sensors: str = "state",
        switch: str = "push",
        skip_idle: bool = True,
        push_max: float = 800.0,
        episode_seconds: float = 8.0,
        **kwargs: Any,
    ):
        """`observed`: parameters appended to the observation, in that order;
        `clip_observed`: a person's value beyond its training range appended as the
        range's edge (False: as it is; a network's inputs beyond training extrapolate).
        `human_policy`: the walking policy (default: the shipped `walking/people`). The
        rest go to `AssistedWalk` (human, torque_limit, sensor_delay, params, ...)."""
        if human_policy is None and kwargs.get("human") is None:
            from fallsafe.policies import shipped

            human_policy = shipped(PEOPLE_WALKER)
        space = self.parameter_space()
        self._observed = [space.get(name).name for name in observed or []]
        self._param_obs = np.zeros(len(self._observed))
        self._clip_observed = clip_observed
        self._restored = False
        super().__init__(
            actuation=actuation,
            sensors=sensors,
            switch=switch,
            skip_idle=skip_idle,
            push_max=push_max,
            episode_seconds=episode_seconds,
            human_policy=human_policy,
            **kwargs,
        )
        size = self.observation_space.shape[0] + len(self._observed)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (size,))

    @classmethod
    def parameter_space(cls) -> ParameterSpace:
        """The people: the human's parameters with the thesis's ranges."""
        return human.parameter_space()

    @classmethod
    def walks_unpushed(
        cls, values: Mapping[str, float], seconds: float = 20.0, seed: int = 0, **kwargs: Any
    ) -> float:
        """How long the person `values` walks unpushed wearing the idle device, up to
        `seconds`, from the start that `seed` draws (`kwargs` go to the task, e.g. its
        `human_policy`)."""
        env = cls(
            switch="off", skip_idle=False, push_max=0.0, episode_seconds=seconds,
            params=dict(values), **kwargs,
        )  # fmt: skip
        env.reset(seed=seed)
        idle = np.zeros(env.action_space.shape)
        while True:
            _, _, fell, truncated, _ = env.step(idle)
            if fell or truncated:
                return float(env.data.time) if fell else seconds

    @classmethod
    def admits(cls, values: Mapping[str, float]) -> bool:
        """Whether the person can take part in the study: they walk 20 s unpushed (the
        condition for reporting any device result on them)."""
        return cls.walks_unpushed(values) >= 20.0

    def set_params(self, values: Mapping[str, float]) -> None:
        super().set_params(values)
        self._param_obs = self.space.normalise(
            self.space.complete(values), self._observed, self._clip_observed
        )

    def restore_state(self, qpos: np.ndarray, qvel: np.ndarray, time: float = 0.0) -> np.ndarray:
        """Put the person in (qpos, qvel) at `time` (the gait's phase follows it) with the
        device on and no push to come, as at an episode's start, and return the
        observation."""
        d = self.data
        d.qpos[:], d.qvel[:], d.time = qpos, qvel, time
        d.xfrc_applied[:] = 0.0
        mujoco.mj_forward(self.model, d)
        self.pushes = []
        self.fall_time = None
        self.is_diverged = False
        self._last_time = float(d.time)
        self.previous_action = np.zeros(len(human.JOINTS))
        self._gait_record = []
        self.sensor.reset()
        self.device_sensors.reset()
        self.human_sensor.reset()
        self.last_torque = np.zeros(self.action_space.shape[0])
        self._restored = True
        self.device_on = True
        return self._observation()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._restored = False
        return super().reset(seed=seed, options=options)

    def _update_switch(self, observation: np.ndarray) -> None:
        if self._restored:  # a restored state's device stays on: its push is behind it
            self.device_on = True
            return
        super()._update_switch(observation)

    def _observation(self) -> np.ndarray:
        obs = super()._observation()
        if not self._observed:
            return obs
        return np.concatenate([obs, self._param_obs]).astype(self.observation_space.dtype)
