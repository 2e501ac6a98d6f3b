"""Rewards scaled by the running spread of the discounted return (SB3's `VecNormalize`,
rewards only), so that PPO's critic learns values of order one whatever the task's reward.

Why: SB3's value network starts with outputs near zero and Adam moves each weight by about
the learning rate per update, so a critic whose targets are hundreds (a walking reward of
3-5 per step at gamma 0.99) spends tens of PPO iterations reaching their scale before it
explains any of their spread; its advantages are meanwhile the returns' noise. The
statistics travel with a checkpoint (`return_statistics`, `restore_return_statistics`), so
that a resumed run scales as the killed one did.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecNormalize


def scaled_rewards(venv: VecEnv, gamma: float) -> VecNormalize:
    """`venv` with its rewards divided by the running std of the `gamma`-discounted return."""
    return VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=gamma)


def return_statistics(env: VecNormalize) -> dict[str, Any]:
    """The running return statistics, as JSON numbers."""
    rms = env.ret_rms
    return {"mean": float(rms.mean), "var": float(rms.var), "count": float(rms.count)}


def restore_return_statistics(env: VecNormalize, statistics: dict[str, Any]) -> None:
    """Put `return_statistics`' numbers back into `env`."""
    env.ret_rms.mean = np.float64(statistics["mean"])
    env.ret_rms.var = np.float64(statistics["var"])
    env.ret_rms.count = statistics["count"]
