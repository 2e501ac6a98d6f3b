"""Settings of `fallsafe train transfer`: task, method, budget, and EAP's error function."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from fallsafe.learn.ppo import LayerWidths, ppo_field
from fallsafe.tasks import (
    ALIENGO_WALK,
    ASSISTIVE_TRANSFER,
    CARTPOLE,
    CARTPOLE_SWINGUP_TRANSFER,
    HOPPER,
    QUADRUPED_IN_PLACE,
    QUADRUPED_WALK,
    WALKER2D,
)

TASKS = {
    "cartpole": CARTPOLE,
    "cartpole-swingup": CARTPOLE_SWINGUP_TRANSFER,
    "hopper": HOPPER,
    "walker2d": WALKER2D,
    "quadruped-in-place": QUADRUPED_IN_PLACE,
    "quadruped-walk": QUADRUPED_WALK,
    "quadruped": ALIENGO_WALK,
    "assistive": ASSISTIVE_TRANSFER,
}
# The thesis's table: policy network and the projected error's size, per task.
NETWORK = {
    "cartpole": [32, 16],
    "cartpole-swingup": [64, 64],
    "hopper": [32, 16],
    "walker2d": [64, 32],
    "quadruped-in-place": [64, 64, 64],
    "quadruped-walk": [64, 64, 64],
    "quadruped": [64, 64, 64],
    "assistive": [64, 64],
}
ERROR_SIZE = {
    "cartpole": 2,
    "cartpole-swingup": 2,
    "hopper": 4,
    "walker2d": 5,
    "quadruped-in-place": 6,
    "quadruped-walk": 6,
    "quadruped": 6,
    "assistive": 6,
}
# The policy's initial log std of its actions: SB3's 0 (std 1 on [-1, 1] actions) for the
# gymnasium tasks; smaller where a = 0 already follows a reference gait or assists, so that
# the first policy explores around it (std 1 on the A1's residual feet falls in every
# episode; std 0.2 never does) rather than from a wreck of it. The assistive task takes
# the recovery policy's own default.
INIT_LOG_STD = {
    "cartpole": 0.0,
    "cartpole-swingup": 0.0,
    "hopper": 0.0,
    "walker2d": 0.0,
    "quadruped-in-place": -1.6,
    "quadruped-walk": -1.6,
    "quadruped": -1.6,
    "assistive": -1.0,
}
# Default budgets on 2 cores (environment steps per method, EAP's error samples included).
BUDGET = {
    "cartpole": 200_000,
    "cartpole-swingup": 500_000,
    "hopper": 1_000_000,
    "walker2d": 1_000_000,
    "quadruped-in-place": 1_000_000,
    "quadruped-walk": 1_000_000,
    "quadruped": 1_000_000,
    "assistive": 1_000_000,
}
# (training, validation, testing) environments: the thesis's 15 people for the device
# (10 in D, 5 testing); for the simulated robots, whose environments are cheap, 50.
ENVIRONMENTS = {
    "cartpole": (20, 10, 20),
    "cartpole-swingup": (20, 10, 20),
    "hopper": (20, 10, 20),
    "walker2d": (20, 10, 20),
    "quadruped-in-place": (20, 10, 20),
    "quadruped-walk": (20, 10, 20),
    "quadruped": (20, 10, 20),
    "assistive": (7, 3, 5),
}
# The largest return of an episode, to normalise zero-shot returns: the pendulum earns 1
# per step of 1000; the walkers have no hard maximum, so a method's best return over the
# testing environments stands in (see fallsafe.methods.transfer.evaluate).
MAX_RETURN = {
    "cartpole": 1000.0,
    "cartpole-swingup": None,
    "hopper": None,
    "walker2d": None,
    "quadruped-in-place": None,
    "quadruped-walk": None,
    "quadruped": None,
    "assistive": None,
}


class TransferConfig(BaseModel):
    """One training run of a zero-shot transfer policy."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    task: Literal[
        "cartpole",
        "cartpole-swingup",
        "hopper",
        "walker2d",
        "quadruped-in-place",
        "quadruped-walk",
        "quadruped",
        "assistive",
    ] = Field(
        "cartpole",
        description="cartpole, cartpole-swingup, hopper, walker2d, quadruped-in-place or "
        "-walk (the A1), quadruped (the Aliengo), assistive",
    )
    method: Literal["eap", "dr", "up"] = Field("eap", description="eap, dr or up")
    total_steps: int | None = Field(None, ge=1000, description="[per-task default]")
    seed: int = Field(0, ge=0, lt=2**32, description="seed")
    n_train_envs: int | None = Field(
        None, ge=1, description="training environments of D [per-task default]"
    )
    n_validation_envs: int | None = Field(
        None, ge=1, description="validation environments of D [per-task default]"
    )
    n_envs: int = Field(8, ge=1, description="copies stepped together")
    n_steps: int = ppo_field("n_steps", 256)
    minibatch: int = ppo_field("minibatch", 256)
    learning_rate: float = ppo_field("learning_rate", 3e-4)
    net: LayerWidths | None = Field(None, description="policy MLP [per-task default]")
    init_log_std: float | None = Field(
        None, ge=-10, le=2, description="initial log std of the actions [per-task default]"
    )
    # EAP only
    pretrain_fraction: float = Field(0.2, ge=0, lt=1, description="of the budget, nominal env")
    rounds: int = Field(4, ge=1, description="error-function fits after pre-training")
    horizon: int = Field(5, ge=1, description="T, steps ahead the error looks")
    error: Literal["projected", "full"] = Field(
        "projected", description="projected (thesis) or full error function"
    )
    error_size: int | None = Field(None, ge=1, description="bottleneck [per-task default]")
    error_samples: int = Field(1000, ge=10, description="states per error-function fit")
    error_hidden: list[int] = Field(
        default_factory=lambda: [64, 64], description="error function's hidden layer widths"
    )
    test_envs: int | None = Field(
        None, ge=1, description="unseen testing environments [per-task default]"
    )
    task_options: dict[str, Any] = Field(
        default_factory=dict,
        description="keyword arguments of the task in training and testing "
        "(assistive: push_min, push_max, ...)",
    )
    critic: Literal["policy", "privileged"] = Field(
        "policy",
        description="what PPO's critic sees: the policy's observation, or also the task's "
        "critic state (assistive: the person's full walking state, the push, every "
        "parameter); the policy acts on its observation either way",
    )
    normalise_reward: bool = Field(
        False,
        description="divide the rewards PPO learns from by the running std of the "
        "discounted return, so that the critic learns values of order one (the returns' "
        "test figures stay unscaled)",
    )
    reward_baseline: Literal["none", "idle"] = Field(
        "none",
        description="'idle': PPO learns from the rewards over those of the zero action "
        "(the idle device) from the same start, played on a twin of each training episode "
        "(twice the simulation; the learning curve is then the gain over it)",
    )
    # ablations
    observable: list[str] | None = Field(
        None, description="parameters given as mu (the rest hidden) [the task's split]"
    )
    reference: Annotated[int, Field(ge=0)] | Literal["centre"] | None = Field(
        None,
        description="EAP's reference: None the nominal env, centre the middle of every "
        "training range, k the k-th draw from the training ranges",
    )

    @model_validator(mode="after")
    def _defaults(self) -> TransferConfig:
        if self.total_steps is None:
            self.total_steps = BUDGET[self.task]
        if self.net is None:
            self.net = NETWORK[self.task]
        if self.init_log_std is None:
            self.init_log_std = INIT_LOG_STD[self.task]
        if self.error_size is None:
            self.error_size = ERROR_SIZE[self.task]
        train, validation, test = ENVIRONMENTS[self.task]
        if self.n_train_envs is None:
            self.n_train_envs = train
        if self.n_validation_envs is None:
            self.n_validation_envs = validation
        if self.test_envs is None:
            self.test_envs = test
        return self

    @property
    def task_id(self) -> str:
        return TASKS[self.task]
