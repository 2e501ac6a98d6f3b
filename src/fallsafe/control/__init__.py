"""Model-based controllers: PD, and (in later issues) LQR, LIP stepping, inverse kinematics."""

from fallsafe.control.pd import StandingPDController, ZeroController, pd_torque

__all__ = ["StandingPDController", "ZeroController", "pd_torque"]
