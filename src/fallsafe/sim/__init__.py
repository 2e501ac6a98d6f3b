"""MuJoCo-level pieces: pushes, fall detection, contact and balance metrics, sensors."""

from fallsafe.sim.balance import BalanceState, balance_state, support_polygon
from fallsafe.sim.contact import ContactMonitor
from fallsafe.sim.falls import FallCriterion, parse_fall_criterion
from fallsafe.sim.push import Push
from fallsafe.sim.sensors import DelayedSensor, imu_reading, joint_encoders

__all__ = [
    "BalanceState",
    "ContactMonitor",
    "DelayedSensor",
    "FallCriterion",
    "Push",
    "balance_state",
    "imu_reading",
    "joint_encoders",
    "parse_fall_criterion",
    "support_polygon",
]
