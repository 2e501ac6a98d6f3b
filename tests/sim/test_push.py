import mujoco
import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.sim import Push


def _push_free_body(model, push: Push, seconds: float) -> np.ndarray:
    data = mujoco.MjData(model)
    while data.time < seconds:
        data.xfrc_applied[:] = 0
        if push.is_active(data.time):
            bid, wrench = push.wrench(model, data)
            data.xfrc_applied[bid] = wrench
        mujoco.mj_step(model, data)
    return data.qvel[:3] * model.body_mass[1]


@pytest.mark.parametrize("direction", [0.0, np.pi / 3, np.pi, 4.0])
def test_momentum_change_of_free_body_equals_impulse(floating_box, direction):
    push = Push("box", direction, magnitude=30.0, duration=0.2, onset=0.1)
    momentum = _push_free_body(floating_box, push, 0.5)
    expected = push.force * push.duration
    assert np.linalg.norm(momentum - expected) <= 0.02 * push.impulse
    assert push.impulse == pytest.approx(6.0)
    assert push.delta_v(2.0) == pytest.approx(3.0)


def test_push_at_a_point_spins_the_body(floating_box):
    centred = _push_free_body(floating_box, Push("box", 0.0, 10.0, 0.1), 0.2)
    data = mujoco.MjData(floating_box)
    push = Push("box", 0.0, 10.0, 0.1, point=(0.0, 0.1, 0.0))
    for _ in range(100):
        bid, wrench = push.wrench(floating_box, data)
        data.xfrc_applied[bid] = wrench if push.is_active(data.time) else 0
        mujoco.mj_step(floating_box, data)
    assert abs(data.qvel[5]) > 0.1  # yaw rate from the off-centre force
    np.testing.assert_allclose(data.qvel[:3] * 2.0, centred, rtol=0.02, atol=1e-6)


def test_push_on_missing_body_names_it(floating_box):
    with pytest.raises(FallsafeError, match="'wing' is not in the model"):
        Push("wing", 0.0, 1.0, 0.1).body_id(floating_box)


def test_bad_push_values():
    with pytest.raises(FallsafeError, match="magnitude"):
        Push("box", 0.0, -1.0, 0.1)
    with pytest.raises(FallsafeError, match="duration"):
        Push("box", 0.0, 1.0, 0.0)
