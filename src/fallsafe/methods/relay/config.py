"""Settings of `fallsafe train relay`: the task, the method, the budget, and the
algorithm's knobs (threshold, discovery, relay reward)."""

from __future__ import annotations

from typing import Literal

import gymnasium as gym
from gymnasium.envs.registration import load_env_creator
from pydantic import BaseModel, ConfigDict, Field, model_validator

from fallsafe.learn.ppo import LayerWidths, ppo_field
from fallsafe.tasks import CARTPOLE_SWINGUP


def task_node_spread(task: str) -> float | None:
    """The relay task's default spread of discovered nodes (its class's `node_spread`), or
    None for an id that is not a registered relay task."""
    try:
        env_class = load_env_creator(gym.spec(task).entry_point)
    except (gym.error.Error, AttributeError, ImportError, ValueError):
        return None
    return getattr(env_class, "node_spread", None)


class StartSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    mean: list[float]
    std: list[float]


# Settings that once chose between the current behaviour and an earlier one. A config (a
# shipped manifest's, say) may still name them with the current value; runs made with the
# earlier one reproduce from the git tag `history-settings` (commit de3df96795).
REMOVED_SETTINGS = {
    "relay_bonus": "reward_units",
    "handover_at_start": True,
    "child_failure": "no_handover",
}


class RelayConfig(BaseModel):
    """One run of a relay method on one task."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    task: str = Field(CARTPOLE_SWINGUP, description="relay task id")
    method: Literal["auto", "manual", "nr", "cl", "one"] = Field(
        "auto", description="auto, manual (the relay methods); nr, cl, one (baselines)"
    )
    steps_per_node: int = Field(150_000, ge=256, description="PPO steps per node")
    # The cart-pole's root from its easy start succeeds 0% after 150k steps, 95% after 300k
    # and 100% after 450k: a node trains until it solves its own start, within a cap.
    node_rounds: int = Field(
        4, ge=1, description="a node trains steps_per_node at a time, at most this many times"
    )
    node_success: float = Field(
        0.8,
        gt=0,
        le=1,
        description="stop training a node once this share of episodes from its start succeed "
        "(the root: the task's success; a child: reaching its parent's good zone)",
    )
    node_retries: int = Field(
        2,
        ge=0,
        description="auto: a child solving under half of node_success after its rounds "
        "moves its start halfway back to its parent's and trains again, this many times",
    )
    node_check_episodes: int = Field(10, ge=1, description="episodes of that check")
    max_nodes: int = Field(10, ge=1, le=20, description="nodes at most")
    chains: int = Field(1, ge=1, le=2, description="auto: chains from either side of the goal")
    alpha: float = Field(30.0, ge=0, le=1e4, description="weight of the parent's value at handover")
    # On the cart-pole, w = 3 and 10 spent each node's value budget on velocity and moved
    # the chain 0.04 of the way per node; w = 100 reached the hanging start in 8 nodes.
    w: float = Field(100.0, ge=0, description="pull of node discovery toward the task's start")
    merge_distance: float = Field(0.05, gt=0, description="normalised distance that merges")
    node_spread: float | None = Field(
        None,
        gt=0,
        description="a discovered node's start std, times the easy start's (None: the "
        "task's own, its class's node_spread: 3 for the cart-pole, 10 for gymnasium's bodies)",
    )
    zone_radius: float = Field(
        3.0, gt=0, description="a good zone's reach from its node's start, in its spreads"
    )
    n_envs: int = Field(8, ge=1, le=256, description="env copies stepped in one process")
    n_steps: int = ppo_field("n_steps", 256)
    minibatch: int = ppo_field("minibatch", 256)
    epochs: int = ppo_field("epochs", 10)
    learning_rate: float = ppo_field("learning_rate", 3e-4)
    gamma: float = ppo_field("gamma", 0.99)
    net: LayerWidths = ppo_field("net", [64, 64])
    threshold_states: int = Field(100, ge=10, description="rollouts of ComputeThreshold")
    threshold_rule: Literal["accuracy", "gini"] = Field(
        "accuracy", description="depth-1 tree grown for accuracy, or scikit-learn's Gini tree"
    )
    threshold_widening: float = Field(
        8.0,
        ge=1,
        description="while all drawn states are good, widen the draw up to this many times "
        "the thesis's 1.5 x covariance (1: the thesis's draw only)",
    )
    good_margin: float = Field(
        2.0, ge=0, description="std below the mean return still good (0: the thesis's rule)"
    )
    refit_value: bool = Field(
        False, description="refit V by regression on the threshold rollouts' returns"
    )
    success_target: float = Field(
        0.8, gt=0, le=1, description="success from the task's start that ends AUTO"
    )
    eval_episodes: int = Field(
        20, ge=1, description="episodes of each evaluation from the task's start"
    )
    manual_starts: list[StartSpec] | None = Field(
        None,
        description="manual: node starts from the goal's side to the task's start "
        "(None: the task's own subtasks)",
    )
    switch: Literal["parent", "best"] = Field(
        "parent",
        description="execution: hand over to the parent only, or re-pick the best node at "
        "every step (switching to non-parent nodes)",
    )
    sequence_from: str | None = Field(None, description="nr, cl, one: an auto run's folder")
    seed: int = Field(0, ge=0, lt=2**32, description="seed")

    @model_validator(mode="before")
    @classmethod
    def _removed_settings(cls, data):
        if not isinstance(data, dict):
            return data
        data = dict(data)
        for key, current in REMOVED_SETTINGS.items():
            if key in data and data.pop(key) != current:
                raise ValueError(
                    f"{key}: its earlier behaviour is no longer a setting (always "
                    f"{current!r} now); runs made with it reproduce from git tag "
                    "history-settings (commit de3df96795)"
                )
        return data

    @model_validator(mode="after")
    def _consistent(self) -> RelayConfig:
        if self.node_spread is None:  # the task's own; an unknown task is refused later
            self.node_spread = task_node_spread(self.task)
        if self.method in ("nr", "cl", "one") and not self.sequence_from:
            raise ValueError(f"method '{self.method}' needs sequence_from (an auto run's folder)")
        return self
