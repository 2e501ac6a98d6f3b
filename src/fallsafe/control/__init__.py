"""Model-based controllers: PD (`pd`), LQR balance (`lqr`), capture-point stepping
(`stepping`), whole-body inverse dynamics on the feet's contacts (`whole_body`)."""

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
