"""Settings of `fallsafe train balance`: the problem, the method, the budget."""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from fallsafe.learn.ppo import LayerWidths, ppo_field

# The two problems (thesis 3.2): what each sets unless the config says otherwise.
PROBLEM_DEFAULTS: dict[str, dict[str, Any]] = {
    "postural": {
        "pushes": {"magnitude_low": 1.0, "magnitude_high": 51.0},
        "adaptive": {"vertices": 8, "initial": 5.0, "k_low": 0.8, "k_high": 1.1},
        "w_d": 0.1,
        "net": [32, 32],
    },
    # Beyond what the LQR alone takes (50-80 N across the sector): pushes that need a step.
    "stepping": {
        "pushes": {
            "magnitude_low": 60.0,
            "magnitude_high": 140.0,
            "direction_low_deg": -45.0,
            "direction_high_deg": 45.0,
        },
        "adaptive": {"vertices": 3, "initial": 60.0, "k_low": 0.7, "k_high": 1.1},
        "w_d": 0.5,
        "net": [32, 32, 32],
    },
}


class PushRange(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    magnitude_low: float = Field(gt=0)
    magnitude_high: float = Field(gt=0)
    direction_low_deg: float = -180.0
    direction_high_deg: float = 180.0


class AdaptiveSampling(BaseModel):
    """The thesis's adaptive push sampling (see fallsafe.learn.push_sampling)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    vertices: int = Field(8, ge=1, description="M, directions of the polygon")
    initial: float = Field(5.0, gt=0, description="initial magnitude of every vertex, N")
    update_every: int = Field(4, ge=1, description="K, iterations between updates")
    k_low: float = Field(0.8, gt=0)
    k_high: float = Field(1.1, gt=0)


class BalanceConfig(BaseModel):
    """One training run of the residual balance policy."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    problem: Literal["postural", "stepping"] = Field(
        "postural",
        description="postural (pushes 1-51 N) or stepping (60-140 N within 45 deg of forward)",
    )
    method: Literal["naive", "uniform", "adaptive"] = Field(
        "adaptive",
        description="naive: residual on PD; uniform: on the model-based controller, "
        "uniform pushes; adaptive: pushes near the region's boundary",
    )
    algorithm: Literal["ppo", "trpo"] = Field("ppo", description="ppo or trpo (thesis)")
    total_steps: int = Field(1_000_000, ge=1, description="environment steps of training")
    batch: int = Field(
        4096, ge=64, le=1_000_000, description="samples per iteration (thesis: 50000)"
    )
    minibatch: int = ppo_field("minibatch", 256)
    n_envs: int = Field(16, ge=1, le=256, description="env copies stepped in one process")
    net: LayerWidths = ppo_field("net", [32, 32])
    init_std: float = Field(0.3, gt=0, description="initial action std (thesis: 0.3)")
    learning_rate: float = ppo_field("learning_rate", 3e-4)
    target_kl: float = Field(0.01, gt=0, description="TRPO step size (thesis: 0.01)")
    seed: int = Field(0, ge=0, lt=2**32, description="seed")
    pushes: PushRange = Field(
        description="training pushes: magnitudes (N) and directions (deg)",
        default_factory=lambda: PushRange(magnitude_low=1.0, magnitude_high=51.0),
    )
    adaptive: AdaptiveSampling = Field(
        default_factory=AdaptiveSampling,
        description="adaptive push sampling: polygon vertices, start (N), update period, k_l, k_u",
    )
    w_d: float = Field(0.1, ge=0, description="COM velocity weight (0.1 postural, 0.5 stepping)")
    torque_scale: float = Field(35.0, gt=0, description="N m per unit of residual torque")
    episode_seconds: float = Field(3.0, gt=0, description="episode length, s")
    eval_every: int = Field(20, ge=1, description="iterations between region evaluations")
    eval_trials: int = Field(3, ge=1, description="trials per point of those evaluations")
    final_trials: int = Field(5, ge=1, description="trials per point of the final region")
    checkpoint_every: int = Field(5, ge=1, description="iterations between checkpoints")

    @model_validator(mode="before")
    @classmethod
    def _problem_defaults(cls, data: Any) -> Any:
        """Fill what the config leaves out from its problem's defaults. Settings given as
        dicts (YAML, the command line, keyword arguments) merge with them key by key; a
        `PushRange` or `AdaptiveSampling` object given whole is taken as it is."""
        if not isinstance(data, dict):
            return data
        problem = data.get("problem", "postural")
        if not isinstance(problem, str) or problem not in PROBLEM_DEFAULTS:
            return data  # the Literal names the problems in its error
        filled = dict(data)
        for key, value in PROBLEM_DEFAULTS[problem].items():
            if key not in filled:
                filled[key] = value
            elif isinstance(value, dict) and isinstance(filled[key], dict):
                filled[key] = value | filled[key]
        return filled

    @model_validator(mode="after")
    def _consistent(self) -> BalanceConfig:
        if self.pushes.magnitude_low >= self.pushes.magnitude_high:
            raise ValueError(
                f"pushes: magnitude_low {self.pushes.magnitude_low} must be below "
                f"magnitude_high {self.pushes.magnitude_high}"
            )
        return self

    @property
    def iterations(self) -> int:
        return math.ceil(self.total_steps / self.batch)


def thesis_full_budget(config: BalanceConfig) -> BalanceConfig:
    """The thesis's budget: TRPO, batch 50000, 1200 iterations."""
    return config.model_copy(
        update={"algorithm": "trpo", "batch": 50_000, "total_steps": 50_000 * 1200}
    )
