"""PPO's settings and the one constructor of a PPO model, shared by every method that
trains with PPO (human walking, recovery, balance, relay nodes, transfer).

A method's config declares the PPO settings it exposes with `ppo_field(name, default)`,
which keeps each setting's bounds and description in one place while the default stays
the method's own; `PPOSettings.of(config)` reads them back (a setting the config does
not expose takes SB3's default) and `new_ppo` builds the model."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:  # the configs import this module without loading PyTorch
    from stable_baselines3 import PPO

#: hidden layer widths, each at least one unit
LayerWidths = list[Annotated[int, Field(ge=1)]]

#: bounds and description of each PPO setting, for `ppo_field`
_SETTINGS: dict[str, dict[str, Any]] = {
    "n_steps": {"ge": 1, "description": "PPO steps per env copy per iteration"},
    "minibatch": {"ge": 8, "description": "PPO minibatch size"},
    "epochs": {"ge": 1, "le": 100, "description": "PPO epochs per iteration"},
    "learning_rate": {"gt": 0, "le": 1, "description": "PPO learning rate"},
    "gamma": {"gt": 0, "le": 1, "description": "discount"},
    "gae_lambda": {"gt": 0, "le": 1, "description": "GAE lambda"},
    "init_log_std": {"ge": -10, "le": 2, "description": "initial log std of the actions"},
    "net": {"min_length": 1, "description": "hidden layer widths (policy and value each)"},
    "use_sde": {
        "description": "generalised state-dependent exploration (gSDE): noise that is a "
        "function of the state, so that it stays consistent over steps"
    },
}


def ppo_field(name: str, default: Any, description: str | None = None) -> Any:
    """The PPO setting `name` as a config field with the method's `default` (and, where
    the method says why it chose it, its own `description`)."""
    spec = dict(_SETTINGS[name])
    if description is not None:
        spec["description"] = description
    if isinstance(default, list):
        return Field(default_factory=lambda: list(default), **spec)
    return Field(default, **spec)


class PPOSettings(BaseModel):
    """The settings of one PPO model; the defaults are SB3's."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    n_steps: int = ppo_field("n_steps", 2048)
    minibatch: int = ppo_field("minibatch", 64)
    epochs: int = ppo_field("epochs", 10)
    learning_rate: float = ppo_field("learning_rate", 3e-4)
    gamma: float = ppo_field("gamma", 0.99)
    gae_lambda: float = ppo_field("gae_lambda", 0.95)
    init_log_std: float = ppo_field("init_log_std", 0.0)
    net: LayerWidths = ppo_field("net", [64, 64])
    use_sde: bool = ppo_field("use_sde", False)

    @classmethod
    def of(cls, config: BaseModel, **overrides: Any) -> PPOSettings:
        """The PPO settings that `config` exposes, with `overrides` on top."""
        values = {k: getattr(config, k) for k in cls.model_fields if hasattr(config, k)}
        values.update(overrides)
        return cls(**{k: v for k, v in values.items() if v is not None})


def new_ppo(
    env: Any,
    settings: PPOSettings,
    seed: int,
    tensorboard_log: str | None = None,
    actor_inputs: int | None = None,
) -> PPO:
    """A fresh PPO model on `env` (a VecEnv): an MLP with tanh units, separate policy and
    value networks of `settings.net`, on the CPU. With `actor_inputs` the policy sees only
    that many first entries of each observation and the critic all of them
    (`fallsafe.learn.critic_state.PrivilegedCriticPolicy`)."""
    import torch
    from stable_baselines3 import PPO

    policy: Any = "MlpPolicy"
    extra: dict[str, Any] = {}
    if actor_inputs is not None:
        from fallsafe.learn.critic_state import PrivilegedCriticPolicy

        policy, extra = PrivilegedCriticPolicy, {"actor_inputs": actor_inputs}
    return PPO(
        policy,
        env,
        learning_rate=settings.learning_rate,
        n_steps=settings.n_steps,
        batch_size=settings.minibatch,
        n_epochs=settings.epochs,
        gamma=settings.gamma,
        gae_lambda=settings.gae_lambda,
        use_sde=settings.use_sde,
        policy_kwargs={
            "net_arch": list(settings.net),
            "log_std_init": settings.init_log_std,
            "activation_fn": torch.nn.Tanh,
            **extra,
        },
        tensorboard_log=tensorboard_log,
        seed=seed,
        device="cpu",
        verbose=0,
    )
