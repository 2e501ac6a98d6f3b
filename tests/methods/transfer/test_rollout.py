import gymnasium as gym
import numpy as np

import fallsafe.tasks  # noqa: F401 - registers the tasks
from fallsafe.methods.transfer.rollout import evaluate_episodes, evaluate_returns
from fallsafe.tasks import CARTPOLE, QUADRUPED_IN_PLACE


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


def test_episodes_say_which_fell_and_take_the_tasks_options():
    """The pendulum falls under zero force and the quadruped stands to its 10 s; without
    reset noise (`options`) every seed starts the pendulum alike, so its falls match."""

    def zero(obs: np.ndarray) -> np.ndarray:
        return np.zeros((len(obs), 12 if obs.shape[1] > 4 else 1))

    (stood,) = evaluate_episodes(QUADRUPED_IN_PLACE, [], zero, [{}], seed=3)
    assert not stood["fell"]
    noisy = evaluate_episodes(CARTPOLE, [], zero, [{}] * 4)
    still = evaluate_episodes(CARTPOLE, [], zero, [{}] * 4, options={"reset_noise_scale": 0.0})
    assert all(e["fell"] for e in noisy + still)
    assert len({e["return"] for e in noisy}) > 1 and len({e["return"] for e in still}) == 1
    assert evaluate_returns(CARTPOLE, [], zero, [{}] * 4) == [e["return"] for e in noisy]
