import gymnasium as gym
import mujoco
import numpy as np
import pytest

import fallsafe  # noqa: F401  registers the ids
from fallsafe.tasks import ALIENGO_WALK
from fallsafe.tasks.aliengo_walk import TARGET_SPEED, VELOCITY_TARGET, W1


def test_an_action_is_a_joint_velocity_target_through_the_servo_damping():
    """The servo's torque at a joint changes by kd V a with the action a there (before the
    torque limit), and nowhere else."""
    env = gym.make(ALIENGO_WALK, init_noise=0.0).unwrapped
    forces = []
    for knee_action in (0.0, 0.1):
        env.reset(seed=0, options={"params": {"kd": 2.5}})
        action = np.zeros(12)
        action[2] = knee_action  # FR knee
        env.set_control(action)
        mujoco.mj_forward(env.model, env.data)
        forces.append(env.data.actuator_force.copy())
    change = forces[1] - forces[0]
    assert change[2] == pytest.approx(2.5 * VELOCITY_TARGET * 0.1, rel=1e-6)
    assert np.abs(np.delete(change, 2)).max() < 1e-9


def test_walking_at_the_target_speed_pays_more_than_standing():
    env = gym.make(ALIENGO_WALK, init_noise=0.0).unwrapped
    env.reset(seed=0)
    env.data.qvel[:] = 0.0
    standing = env.reward()
    env.data.qvel[0] = TARGET_SPEED
    assert env.reward() - standing == pytest.approx(W1, rel=1e-6)
