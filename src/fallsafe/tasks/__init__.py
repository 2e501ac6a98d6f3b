"""Gymnasium environments built from bodies, sim and params; `fallsafe/...` ids."""

from gymnasium.envs.registration import register, registry

COMAN_STAND = "fallsafe/ComanStand-v0"
COMAN_BALANCE = "fallsafe/ComanBalance-v0"
CARTPOLE = "fallsafe/Cartpole-v0"
CARTPOLE_SWINGUP_TRANSFER = "fallsafe/CartpoleSwingUpTransfer-v0"
HOPPER = "fallsafe/Hopper-v0"
WALKER2D = "fallsafe/Walker2d-v0"
HUMAN_WALK = "fallsafe/HumanWalk-v0"
ASSISTED_WALK = "fallsafe/AssistedWalk-v0"
ASSISTIVE_TRANSFER = "fallsafe/AssistiveTransfer-v0"
CARTPOLE_SWINGUP = "fallsafe/CartpoleSwingUp-v0"
HOPPER_GETUP = "fallsafe/HopperGetUp-v1"
WALKER_PUSHED = "fallsafe/WalkerPushed-v0"
WALKER_GETUP = "fallsafe/WalkerGetUp-v1"
HUMANOID_OFF_PLANE = "fallsafe/HumanoidOffPlane-v0"
QUADRUPED_IN_PLACE = "fallsafe/QuadrupedInPlace-v0"
QUADRUPED_WALK = "fallsafe/QuadrupedWalk-v0"
ALIENGO_WALK = "fallsafe/AliengoWalk-v0"

if COMAN_STAND not in registry:
    # 5 s episodes at the default 100 Hz control.
    register(
        COMAN_STAND, entry_point="fallsafe.tasks.coman_stand:ComanStand", max_episode_steps=500
    )

if COMAN_BALANCE not in registry:
    # The task ends its own episodes (episode_seconds), so no TimeLimit wrapper.
    register(COMAN_BALANCE, entry_point="fallsafe.tasks.coman_balance:ComanBalance")

if HUMAN_WALK not in registry:
    # The task ends its own episodes (episode_seconds).
    register(HUMAN_WALK, entry_point="fallsafe.tasks.human_walk:HumanWalk")

if ASSISTED_WALK not in registry:
    register(ASSISTED_WALK, entry_point="fallsafe.tasks.assisted_walk:AssistedWalk")

if ASSISTIVE_TRANSFER not in registry:
    register(ASSISTIVE_TRANSFER, entry_point="fallsafe.tasks.assistive_transfer:AssistiveTransfer")

# The quadruped's tasks end their own episodes (episode_seconds).
for _id, _entry in ((QUADRUPED_IN_PLACE, "QuadrupedInPlace"), (QUADRUPED_WALK, "QuadrupedWalk")):
    if _id not in registry:
        register(_id, entry_point=f"fallsafe.tasks.quadruped:{_entry}")
if ALIENGO_WALK not in registry:
    register(ALIENGO_WALK, entry_point="fallsafe.tasks.aliengo_walk:AliengoWalk")

# Relay networks' tasks (thesis 3.3): the episode lengths of their gymnasium originals.
# (The get-up tasks' v0, which paid forward motion lying down, is at git tag
# history-settings, commit de3df96795.)
for _id, _entry, _steps, _kwargs in (
    (CARTPOLE_SWINGUP, "CartpoleSwingUp", None, {}),
    (HOPPER_GETUP, "HopperGetUp", 1000, {}),
    (WALKER_PUSHED, "WalkerPushed", 1000, {}),
    (WALKER_GETUP, "WalkerGetUp", 1000, {}),
    (HUMANOID_OFF_PLANE, "HumanoidOffPlane", 1000, {}),
):
    if _id not in registry:
        register(
            _id,
            entry_point=f"fallsafe.tasks.relay:{_entry}",
            max_episode_steps=_steps,
            kwargs=_kwargs,
        )

# Chapter 5's transfer tasks: gymnasium's own episode lengths (their v5 ids use 1000 steps).
for _id, _entry in (
    (CARTPOLE, "Cartpole"),
    (CARTPOLE_SWINGUP_TRANSFER, "CartpoleSwingUp"),
    (HOPPER, "Hopper"),
    (WALKER2D, "Walker2d"),
):
    if _id not in registry:
        register(_id, entry_point=f"fallsafe.tasks.transfer:{_entry}", max_episode_steps=1000)

__all__ = [
    "ASSISTED_WALK",
    "ASSISTIVE_TRANSFER",
    "CARTPOLE_SWINGUP",
    "HOPPER_GETUP",
    "HUMANOID_OFF_PLANE",
    "QUADRUPED_IN_PLACE",
    "QUADRUPED_WALK",
    "ALIENGO_WALK",
    "WALKER_GETUP",
    "WALKER_PUSHED",
    "CARTPOLE",
    "CARTPOLE_SWINGUP_TRANSFER",
    "COMAN_BALANCE",
    "COMAN_STAND",
    "HOPPER",
    "WALKER2D",
]
