"""Every registered fallsafe/... environment passes the ecosystem's standard checks."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import fallsafe  # noqa: F401  registers the ids

IDS = sorted(i for i in gym.registry if i.startswith("fallsafe/"))


def test_the_registry_holds_every_task():
    assert len(IDS) >= 14
    assert {"fallsafe/HumanWalk-v0", "fallsafe/AssistedWalk-v0", "fallsafe/ComanStand-v0"} <= set(
        IDS
    )


@pytest.mark.parametrize("env_id", IDS)
def test_environment_passes_gymnasium_and_sb3_checks_and_renders(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # advice (unbounded boxes, old versions), not errors
        env = gym.make(env_id, render_mode="rgb_array")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(gym.make(env_id).unwrapped, warn=False)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == env.observation_space.dtype
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    assert frame.std() > 1.0  # a scene, not a blank frame
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_every_episode_has_a_time_limit(env_id):
    """Either the registration's max_episode_steps or the task's own episode length."""
    env = gym.make(env_id).unwrapped
    own = getattr(env, "episode_seconds", None) or getattr(env, "episode_steps", None)
    assert gym.spec(env_id).max_episode_steps or own, env_id
