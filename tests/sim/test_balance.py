import mujoco
import numpy as np
import pytest

from fallsafe.sim import balance_state
from fallsafe.sim.balance import margin_of_stability


def test_margin_sign_and_size():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert margin_of_stability(np.array([0.5, 0.5]), square) == pytest.approx(0.5)
    assert margin_of_stability(np.array([1.2, 0.5]), square) == pytest.approx(-0.2)


def test_xcom_of_standing_humanoid(standing_coman):
    env, _ = standing_coman
    env.data.qvel[0] = 0.3  # the whole body moving forward
    mujoco.mj_forward(env.model, env.data)
    state = balance_state(env.model, env.data, root_body=1)
    omega = np.sqrt(9.81 / state.com[2])
    np.testing.assert_allclose(state.xcom, state.com[:2] + state.com_velocity[:2] / omega)
    assert state.com_velocity[0] == pytest.approx(0.3, abs=0.03)
    still = balance_state(env.model, env.data, root_body=1)
    assert still.margin == pytest.approx(state.margin)
    env.data.qvel[0] = 0.0
    mujoco.mj_forward(env.model, env.data)
    assert balance_state(env.model, env.data, root_body=1).margin > state.margin
