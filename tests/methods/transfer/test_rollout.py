import gymnasium as gym
import numpy as np

import fallsafe.tasks  # noqa: F401 - registers the tasks
from fallsafe.methods.transfer.rollout import evaluate_returns
from fallsafe.tasks import QUADRUPED_IN_PLACE


def test_evaluation_episodes_end_where_the_task_ends_them():
    """The quadruped's tasks end their episodes at 10 s (truncated): the evaluation's
    return is that episode's, not 1000 steps' worth."""

    def zero(obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), 12))

    (returned,) = evaluate_returns(QUADRUPED_IN_PLACE, [], zero, [{}], seed=3)
    env = gym.make(QUADRUPED_IN_PLACE)
    env.reset(seed=3, options={"params": {}})
    total, steps = 0.0, 0
    while True:
        _, reward, terminated, truncated, _ = env.step(np.zeros(12))
        total, steps = total + reward, steps + 1
        if terminated or truncated:
            break
    assert steps == 200
    assert returned == total
