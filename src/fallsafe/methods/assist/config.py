"""The settings of the exoskeleton's methods: the human walking policy, the fall predictor
and the recovery policy (thesis chapter 4). Kept apart from their trainers so that the
command line reads them without loading PyTorch."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from fallsafe.bodies import exo
from fallsafe.cores import MAX_WORKERS
from fallsafe.learn.ppo import LayerWidths, ppo_field

#: consecutive fall predictions (one per 20 ms control step) before the predictor fires
DEFAULT_CONFIRM = 5


class WalkingConfig(BaseModel):
    """One training run of the human walking policy."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    total_steps: int = Field(30_000_000, ge=1, description="environment steps (50 Hz)")
    n_envs: int = Field(16, ge=1, le=256, description="env copies stepped in one process")
    n_steps: int = ppo_field("n_steps", 512)
    minibatch: int = ppo_field("minibatch", 2048)
    epochs: int = ppo_field("epochs", 5)
    # lr, gamma and the initial std: the best of three runs (commit f86d485)
    learning_rate: float = ppo_field("learning_rate", 3e-4)
    gamma: float = ppo_field("gamma", 0.98)
    gae_lambda: float = ppo_field("gae_lambda", 0.95)
    init_log_std: float = ppo_field("init_log_std", -1.6)
    net: LayerWidths = ppo_field("net", [128, 128])
    action_scale: float = Field(0.5, gt=0, description="rad per unit of action")
    episode_seconds: float = Field(10.0, gt=1, description="episode length, s")
    push_max: float = Field(800.0, ge=0, description="largest training push, N (50 ms)")
    extended_observation: bool = Field(
        False, description="phase as (sin, cos) and the previous action observed"
    )
    straight: bool = Field(
        False,
        description="observe the heading and reward facing +x (HumanWalk's `straight`)",
    )
    joint_strength: str = Field(
        "uniform",
        pattern="^(uniform|human)$",
        description="every joint at the torque limit, or human.STRENGTH's profile",
    )
    person: dict[str, float] = Field(
        default_factory=dict,
        description="the person walked: human parameters that differ from the default "
        "body's (fallsafe.bodies.human, e.g. torque_limit), kept by drawn bodies",
    )
    body_sampling_from: int | None = Field(
        5_000_000, ge=0, description="steps after which each episode draws a new person"
    )
    body_sampling_survival: float = Field(
        0.5, ge=0, le=1, description="...and once this fraction of episodes walk to the end"
    )
    body_widening_steps: int = Field(
        5_000_000, ge=0, description="steps over which drawn bodies widen to the full ranges"
    )
    default_body_envs: int = Field(
        4, ge=0, description="envs that keep the default body once bodies are drawn"
    )
    dynamics_sampling: Literal["none", "train", "all"] = Field(
        "none",
        description="with the drawn bodies, draw hidden dynamics too: 'train' ranges, or "
        "'all' (training and testing ranges' span), widening alike",
    )
    init_policy: str | None = Field(
        None,
        description="a walking run (or shipped name) whose weights start this run, "
        "same observation and action",
    )
    threads: int | None = Field(None, ge=1, description="physics threads [cores]")
    seed: int = Field(0, ge=0, lt=2**32, description="seed")
    checkpoint_every: int = Field(10, ge=1, description="iterations between checkpoints")

    @model_validator(mode="after")
    def _known_person(self) -> WalkingConfig:
        from fallsafe.bodies import human
        from fallsafe.errors import FallsafeError

        try:
            human.parameter_space().complete(self.person)
        except FallsafeError as err:
            raise ValueError(f"person: {err}") from None
        return self


class PredictorConfig(BaseModel):
    """Data and model of one fall predictor."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    sensors: Literal["imu", "encoders", "both"] = Field("both", description="imu, encoders or both")
    actuation: Literal["2d", "3d"] = Field(
        "2d", description="2d or 3d (which hips the encoders read)"
    )
    sensor_delay: float = Field(0.04, ge=0.0, le=0.5, description="device sensing delay, s")
    samples: int = Field(50_000, ge=100, le=2_000_000, description="training samples")
    per_rollout: int = Field(20, ge=1, le=200, description="samples drawn from each rollout")
    window: float = Field(0.4, gt=0.0, le=3.0, description="s of samples after the push")
    window_start: float = Field(0.2, ge=0.0, le=3.0, description="s after the push they start")
    history: int = Field(3, ge=1, le=20, description="readings stacked into one sample")
    history_step: int = Field(5, ge=1, le=50, description="control steps between them")
    confirm: int = Field(
        DEFAULT_CONFIRM,
        ge=1,
        le=50,
        description="consecutive fall predictions before it fires (use only, not training)",
    )
    unpushed_fraction: float = Field(
        0.1, ge=0.0, lt=1.0, description="share of samples taken before the push"
    )
    horizon: float = Field(2.5, gt=0.2, le=20.0, description="s after the push to label a fall")
    push_max: float = Field(800.0, gt=0.0, le=1e5, description="largest push, N (thesis 800)")
    bodies: Literal["default", "train"] = Field(
        "train", description="the default body only, or people drawn from the training ranges"
    )
    cv_folds: int = Field(
        6, ge=2, le=20, description="folds of the reported cross-validation (thesis 6)"
    )
    search_samples: int = Field(6000, ge=100, description="samples for the C, gamma search")
    C: list[float] = Field(
        default_factory=lambda: [1.0, 10.0, 100.0], description="SVM C values the grid search tries"
    )
    gamma: list[float] = Field(
        default_factory=lambda: [0.03, 0.1, 0.3],
        description="RBF gamma values the grid search tries",
    )
    human_policy: str | None = Field(None, description="walking policy (default: shipped)")
    workers: int | None = Field(
        None, ge=1, le=MAX_WORKERS, description="processes for the rollouts"
    )
    seed: int = Field(0, ge=0, lt=2**32, description="seed")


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
    switch_delay: float = Field(
        0.0, ge=0, le=1, description="s after the push's onset that switch=push turns it on"
    )
    predictor: str | None = Field(None, description="predictor folder, for switch=predictor")
    push_max: float = Field(800.0, gt=0, le=1e5, description="largest training push, N (thesis)")
    push_min: float = Field(0.0, ge=0, le=1e5, description="smallest training push, N")
    push_boundary: str | None = Field(
        None,
        description="a region.json (or gait.json) of the human alone: training pushes take "
        "its largest survived force in their direction times a factor in push_scale "
        "(push_min and push_max then unused)",
    )
    push_scale: tuple[float, float] = Field(
        (0.8, 1.3), description="factors of the push_boundary force, from and to"
    )
    episode_seconds: float = Field(
        8.0,
        gt=2.0,
        le=60.0,
        description="episode length, s (8: 4 s episodes end before a third of the falls)",
    )
    skip_idle: bool = Field(
        True, description="step the human alone while the device is off (AssistedWalk)"
    )
    action_repeat: int = Field(
        1, ge=1, le=50, description="control steps (20 ms) the device holds each action"
    )
    switch_clock: bool = Field(
        False, description="observe the seconds since the device switched on (AssistedWalk)"
    )
    plan_pieces: int = Field(
        0,
        ge=0,
        le=50,
        description="0: torques decided as the device goes; K: one plan of K held pieces "
        "chosen at each switch-on (AssistedWalk)",
    )
    total_steps: int = Field(
        1_000_000, ge=1, description="environment steps (50 Hz; with plans, plans chosen)"
    )
    n_envs: int = Field(8, ge=1, le=256, description="env copies stepped in one process")
    n_steps: int = ppo_field("n_steps", 256)
    minibatch: int = ppo_field("minibatch", 512)
    epochs: int = ppo_field("epochs", 5)
    learning_rate: float = ppo_field("learning_rate", 3e-4)
    gamma: float = ppo_field("gamma", 0.99, "discount (0.99: a 2 s horizon spans a fall)")
    gae_lambda: float = ppo_field("gae_lambda", 0.95)
    init_log_std: float = ppo_field("init_log_std", -1.0)
    net: LayerWidths = ppo_field("net", [64, 64], "hidden layer widths (thesis 64 x 64)")
    use_sde: bool = ppo_field("use_sde", False)
    normalise_reward: bool = Field(
        False,
        description="divide the rewards PPO learns from by the running std of the "
        "discounted return, so that the critic learns values of order one (the curve "
        "keeps the task's own returns)",
    )
    threads: int | None = Field(1, ge=1, le=256, description="physics threads")
    seed: int = Field(0, ge=0, lt=2**31, description="seed")
    checkpoint_every: int = Field(10, ge=1, description="iterations between checkpoints")

    @model_validator(mode="after")
    def _consistent(self) -> RecoveryConfig:
        if self.plan_pieces and not self.skip_idle:
            raise ValueError("plan_pieces needs skip_idle: each training step is then one plan")
        if self.switch_delay and self.switch != "push":
            raise ValueError("switch_delay applies to switch 'push' only")
        if self.switch == "predictor" and self.predictor is None:
            raise ValueError("switch 'predictor' needs predictor: a fall predictor folder")
        if self.push_min > self.push_max:
            raise ValueError(f"push_min {self.push_min} N is above push_max {self.push_max} N")
        lo, hi = self.push_scale
        if not 0.0 <= lo <= hi <= 10.0:
            raise ValueError(f"push_scale {list(self.push_scale)}: expected 0 <= from <= to <= 10")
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
