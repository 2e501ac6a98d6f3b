"""Humanoid push recovery (thesis 3.2): LQR balance plus a learned residual policy, trained
with uniform or adaptive sampling of pushes near the region of attraction's boundary."""

from fallsafe.methods.balance.config import BalanceConfig
from fallsafe.methods.balance.train import BalanceTraining

__all__ = ["BalanceConfig", "BalanceTraining"]
