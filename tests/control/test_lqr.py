import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from fallsafe.control.lqr import InvertedPendulum, LQRBalance, lqr_gain, tilt_state

PENDULUM = InvertedPendulum(mass=28.9, com_height=0.45, inertia_pitch=7.7, inertia_roll=7.9)


@pytest.mark.parametrize("q", [(100, 100, 1, 1), (1000, 1000, 10, 10), (2000, 2000, 20, 20)])
def test_gain_solves_the_riccati_equation_and_stabilises(q):
    A, B = PENDULUM.linear_model()
    Q, R = np.diag(q), np.diag([0.005, 0.005])
    K = lqr_gain(A, B, Q, R)
    P = solve_continuous_are(A, B, Q, R)
    residual = A.T @ P + P @ A - P @ B @ np.linalg.solve(R, B.T) @ P + Q
    assert np.abs(residual).max() < 1e-6 * np.abs(P).max()
    np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ P))
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)
    # Open loop, the pendulum falls: one eigenvalue sqrt(m g l / I) > 0.
    assert np.linalg.eigvals(A).real.max() == pytest.approx(
        np.sqrt(28.9 * 9.81 * 0.45 / 7.7), rel=1e-6
    )


def test_position_gain_of_a_decoupled_pendulum():
    # Per plane, K_p = m g l + sqrt((m g l)^2 + q / r): the gravity term adds to sqrt(q/r).
    K = LQRBalance(PENDULUM).K
    mgl = 28.9 * 9.81 * 0.45
    assert K[0, 0] == pytest.approx(mgl + np.sqrt(mgl**2 + 1000 / 0.005), rel=1e-6)
    assert K[0, 1] == pytest.approx(0.0, abs=1e-9) and K[1, 0] == pytest.approx(0.0, abs=1e-9)


def test_torque_opposes_the_lean_and_splits_ankle_first():
    lqr = LQRBalance(PENDULUM, ankle_limit=(20.0, 20.0))
    leaning_forward = tilt_state(np.array([0.02, 0.0, 0.0]), np.zeros(3), 0.45)
    torque = lqr.body_torque(leaning_forward)
    assert torque[0] < 0 and torque[1] == pytest.approx(0.0)
    ankle, hip = lqr.split(np.array([-30.0, 5.0]))
    np.testing.assert_allclose(ankle, [-20.0, 5.0])
    np.testing.assert_allclose(hip, [-10.0, 0.0])


def test_tilt_state_signs():
    state = tilt_state(np.array([0.1, 0.1, 0.0]), np.array([1.0, 1.0, 0.0]), 0.5)
    assert state[0] > 0 and state[1] < 0  # COM ahead: pitch +; COM to the left: roll -
    assert state[2] == pytest.approx(2.0) and state[3] == pytest.approx(-2.0)
