"""The exoskeleton's recovery policy (thesis 4.3): PPO on fallsafe/AssistedWalk-v0.

The device is the agent: it sees its own sensors only, adds hip torques (saturated at the
design's limit) while the human policy keeps walking, and is rewarded for keeping the
gait (the thesis's reward, `fallsafe.tasks.assisted_walk`). Each training episode walks
`episode_seconds` with one 50 ms pelvis push at a random time from 1 s on, direction
uniform over 360 deg and magnitude uniform in [`push_min`, `push_max`] N; the device acts from the
push's onset (`switch: push`), which is where a predictor that fires at once would turn
it on, or from the predictor's firing (`switch: predictor` with `predictor` set).
MLP 64 x 64 (thesis); checkpoints every `checkpoint_every` iterations and resumes.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from fallsafe.bodies import exo
from fallsafe.learn.ppo_run import PPORun
from fallsafe.learn.vec_env import BatchedVecEnv
from fallsafe.tasks import ASSISTED_WALK


class RecoveryConfig(BaseModel):
    """One training run of a device design's recovery policy."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    actuation: Literal["2d", "3d"] = Field(
        "2d", description="2d: hip flexion; 3d: flexion and adduction"
    )
    sensors: Literal["imu", "encoders", "both"] = Field("both", description="imu, encoders or both")
    torque_limit: float = Field(exo.TORQUE_LIMIT, gt=0, le=500, description="N m per motor")
    sensor_delay: float = Field(0.04, ge=0, le=0.5, description="device sensing delay, s")
    device_mass: float = Field(exo.DEVICE_MASS, gt=0, le=30, description="kg")
    human_policy: str | None = Field(None, description="walking policy folder (shipped)")
    switch: Literal["push", "predictor"] = Field(
        "push",
        description="push: the device acts from the push; predictor: from the predictor's firing",
    )
    predictor: str | None = Field(None, description="predictor folder, for switch=predictor")
    push_max: float = Field(1500.0, gt=0, le=1e5, description="largest training push, N")
    push_min: float = Field(0.0, ge=0, le=1e5, description="smallest training push, N")
    episode_seconds: float = Field(4.0, gt=2.0, le=60.0, description="episode length, s")
    skip_idle: bool = Field(
        True, description="step the human alone while the device is off (AssistedWalk)"
    )
    total_steps: int = Field(1_000_000, ge=1, description="environment steps (50 Hz)")
    n_envs: int = Field(8, ge=1, le=256, description="env copies stepped in one process")
    n_steps: int = Field(256, ge=8, description="steps per env per iteration")
    minibatch: int = Field(512, ge=8, description="PPO minibatch size")
    epochs: int = Field(5, ge=1, le=100, description="PPO epochs per iteration")
    learning_rate: float = Field(3e-4, gt=0, le=1, description="PPO learning rate")
    gamma: float = Field(0.99, gt=0, le=1, description="0.99: a 2 s horizon spans a fall")
    gae_lambda: float = Field(0.95, gt=0, le=1, description="GAE lambda")
    init_log_std: float = Field(-1.0, ge=-10, le=2, description="initial log std of actions")
    net: list[int] = Field(
        default_factory=lambda: [64, 64], description="hidden layer widths (thesis 64 x 64)"
    )
    threads: int | None = Field(1, ge=1, le=256, description="physics threads")
    seed: int = Field(0, ge=0, lt=2**31, description="seed")
    checkpoint_every: int = Field(10, ge=1, description="iterations between checkpoints")

    @model_validator(mode="after")
    def _consistent(self) -> RecoveryConfig:
        if self.switch == "predictor" and self.predictor is None:
            raise ValueError("switch 'predictor' needs predictor: a fall predictor folder")
        if self.push_min > self.push_max:
            raise ValueError(f"push_min {self.push_min} N is above push_max {self.push_max} N")
        if any(width < 1 for width in self.net):
            raise ValueError(f"net {self.net}: expected layer widths >= 1")
        return self

    def design(self) -> dict[str, Any]:
        """The device design the policy is for (AssistedWalk's arguments)."""
        return {
            "actuation": self.actuation,
            "sensors": self.sensors,
            "torque_limit": self.torque_limit,
            "sensor_delay": self.sensor_delay,
            "device_mass": self.device_mass,
        }


class RecoveryTraining(PPORun):
    """`run()` trains and writes policy.zip, curve.json and manifest.json into `out`."""

    method = "recovery"
    task = ASSISTED_WALK

    def task_kwargs(self) -> dict[str, Any]:
        c = self.config
        kwargs = {
            **c.design(),
            "human_policy": c.human_policy,
            "switch": c.switch,
            "push_max": c.push_max,
            "push_min": c.push_min,
            "episode_seconds": c.episode_seconds,
            "skip_idle": c.skip_idle,
        }
        if c.predictor is not None:
            kwargs["predictor"] = c.predictor
        return kwargs

    def make_env(self, seed: int) -> BatchedVecEnv:
        from fallsafe.tasks.assisted_walk import AssistedWalk, load_human

        c = self.config
        human, options = load_human(c.human_policy)  # one copy serves every env
        kwargs = {k: v for k, v in self.task_kwargs().items() if k != "human_policy"}
        env = BatchedVecEnv(
            [
                lambda: AssistedWalk(human=human, human_options=options, **kwargs)
                for _ in range(c.n_envs)
            ],
            threads=c.threads,
            seed=seed,
        )
        env.max_episode_steps = int(round(c.episode_seconds / env.envs[0].dt)) + 1
        return env
