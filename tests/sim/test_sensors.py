import numpy as np
import pytest

from fallsafe.sim import DelayedSensor, imu_reading, joint_encoders


def test_delay_returns_the_reading_from_that_long_ago():
    sensor = DelayedSensor(delay=0.04)
    seen = [sensor.observe(t * 0.01, np.array([t])) for t in range(10)]
    assert [s[0] for s in seen] == [0, 0, 0, 0, 0, 1, 2, 3, 4, 5]


def test_noise_is_seeded():
    a = DelayedSensor(noise_std=0.1, seed=3).observe(0.0, np.zeros(4))
    b = DelayedSensor(noise_std=0.1, seed=3).observe(0.0, np.zeros(4))
    np.testing.assert_array_equal(a, b)
    assert np.std(a) > 0


def test_imu_at_rest_feels_gravity_and_encoders_read_joints(standing_coman):
    env, _ = standing_coman
    imu = imu_reading(env.model, env.data, "imu")
    assert np.linalg.norm(imu["linear_acceleration"]) == pytest.approx(9.81, rel=0.05)
    assert np.linalg.norm(imu["angular_velocity"]) < 0.2
    enc = joint_encoders(env.model, env.data, ["right_knee", "left_knee"])
    np.testing.assert_allclose(enc["angle"], 0.4, atol=0.1)


def test_roll_pitch_yaw_inverts_the_z_y_x_rotation():
    from scipy.spatial.transform import Rotation

    from fallsafe.sim.sensors import roll_pitch_yaw

    angles = np.array([[0.3, -0.2, 1.1], [-1.0, 0.5, -2.5], [0.0, 0.0, 0.0]])  # roll, pitch, yaw
    xyzw = Rotation.from_euler("ZYX", angles[:, ::-1]).as_quat()
    wxyz = np.roll(xyzw, 1, axis=-1)
    np.testing.assert_allclose(roll_pitch_yaw(wxyz), angles, atol=1e-12)
