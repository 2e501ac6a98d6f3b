"""Model-based controllers: PD, and (in later issues) LQR, LIP stepping, inverse kinematics."""

from fallsafe.control.pd import (
    ConstantController,
    RandomController,
    StandingPDController,
    ZeroController,
    pd_torque,
)

__all__ = [
    "ConstantController",
    "RandomController",
    "StandingPDController",
    "ZeroController",
    "pd_torque",
]
