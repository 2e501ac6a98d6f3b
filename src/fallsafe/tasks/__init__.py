"""Gymnasium environments built from bodies, sim and params; `fallsafe/...` ids."""

from gymnasium.envs.registration import register, registry

from fallsafe.tasks.base import PushableEnv

COMAN_STAND = "fallsafe/ComanStand-v0"
COMAN_BALANCE = "fallsafe/ComanBalance-v0"

if COMAN_STAND not in registry:
    # 5 s episodes at the default 100 Hz control.
    register(
        COMAN_STAND, entry_point="fallsafe.tasks.coman_stand:ComanStand", max_episode_steps=500
    )

if COMAN_BALANCE not in registry:
    # The task ends its own episodes (episode_seconds), so no TimeLimit wrapper.
    register(COMAN_BALANCE, entry_point="fallsafe.tasks.coman_balance:ComanBalance")

__all__ = ["COMAN_BALANCE", "COMAN_STAND", "PushableEnv"]
