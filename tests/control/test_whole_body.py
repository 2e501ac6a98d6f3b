import mujoco
import numpy as np
import pytest

from fallsafe.bodies import coman
from fallsafe.control.whole_body import (
    StanceFoot,
    SwingFoot,
    moment_about,
    orientation_error,
    yaw_rotation,
)
from fallsafe.tasks.coman_balance import ComanBalance

HALF_LENGTH = (coman.FOOT_X[1] - coman.FOOT_X[0]) / 2


def test_moment_about_a_point_adds_the_forces_lever():
    rng = np.random.default_rng(0)
    r, force, moment = rng.normal(size=(3, 3))
    np.testing.assert_allclose(moment_about(r) @ np.r_[force, moment], moment + np.cross(r, force))


def test_orientation_error_is_the_rotation_vector_to_the_target():
    np.testing.assert_allclose(
        orientation_error(np.eye(3), yaw_rotation(0.3)), [0.0, 0.0, 0.3], atol=1e-12
    )
    np.testing.assert_allclose(orientation_error(yaw_rotation(0.2), yaw_rotation(0.2)), 0.0)


def _hold(
    env: ComanBalance, standing: list[int], lift: float, seconds: float, over: list[int]
) -> list:
    """Drive COMAN with the whole-body controller alone (servos holding no force), the
    centre of pressure by the capture-point law (p = xi + (xi - centre of the feet `over`),
    on the standing soles) and any other foot held `lift` m up.
    Returns (COM height, wrenches, torques, solved) per control step."""
    m, d, wb = env.model, env.data, env.whole_body
    lifted = {k: d.xpos[env._ankles[k]] + [0.0, 0.0, lift] for k in (0, 1) if k not in standing}
    record = []
    for _ in range(round(seconds / env.dt)):
        mujoco.mj_subtreeVel(m, d)
        sites, feet = d.site_xpos[env._foot_sites], []
        for k in standing:
            centre = sites[2 * k : 2 * k + 2].mean(axis=0)
            feet.append(
                StanceFoot(env._feet_bodies[k], centre, HALF_LENGTH, coman.FOOT_HALF_WIDTH, centre)
            )
        centre = np.mean([sites[2 * k : 2 * k + 2].mean(axis=0) for k in over], axis=0)
        soles = sites[[i for k in standing for i in (2 * k, 2 * k + 1)], :2]
        xi = env.capture()
        pressure = centre.copy()
        pressure[:2] = np.clip(2 * xi - centre[:2], soles.min(axis=0), soles.max(axis=0))
        com = d.subtree_com[env._pelvis]
        acceleration = 9.81 / env.pendulum.com_height * (com[:2] - pressure[:2])
        swing = None
        for k, target in lifted.items():
            swing = SwingFoot(
                env._feet_bodies[k], d.xpos[env._ankles[k]].copy(), target,
                np.zeros(3), np.zeros(3), 0.0,
            )  # fmt: skip
        tau = wb.torques(d, feet, pressure, acceleration, env._com_height, 0.0, swing)
        d.ctrl[env._motors] = tau
        d.ctrl[env._servos] = d.qpos[env._qadr] + (coman.KD / coman.KP) * d.qvel[env._vadr]
        mujoco.mj_step(m, d, env.frame_skip)
        record.append((float(com[2]), wb.wrenches.copy(), tau, wb.solved))
    return record


@pytest.mark.parametrize("standing", [[0, 1], [1]], ids=["both feet", "right foot"])
def test_the_controller_stands_the_robot_within_its_contacts_and_limits(standing):
    env = ComanBalance(model_based="stepping")
    env.reset(seed=0)
    if len(standing) == 1:  # first the weight onto the standing foot, on both feet
        _hold(env, [0, 1], lift=0.0, seconds=0.6, over=standing)
    record = _hold(env, standing, lift=0.03, seconds=1.0, over=standing)
    heights = np.array([r[0] for r in record])
    # Standing, and on one foot not sinking: the stance leg holds the COM up.
    assert heights.min() > env._com_height - 0.01
    if len(standing) == 1:
        left_ankle = env.data.xpos[env._ankles[0], 2]
        assert left_ankle > env.data.xpos[env._ankles[1], 2] + 0.02  # the left foot is up
    for _, wrenches, tau, solved in record:
        assert solved
        assert np.all(np.abs(tau) <= env._torque_limit + 1e-9)
        assert len(wrenches) == len(standing)
    # Each foot pushes and its centre of pressure stays on its sole (checked in the foot's
    # frame, where the sole is level at the end).
    rot = env.data.xmat[env._feet_bodies[standing[0]]].reshape(3, 3)
    force, moment = rot.T @ record[-1][1][0][:3], rot.T @ record[-1][1][0][3:]
    assert force[2] >= env.whole_body.w.fz_min - 1e-6
    assert abs(moment[1] / force[2]) <= HALF_LENGTH
    assert abs(moment[0] / force[2]) <= coman.FOOT_HALF_WIDTH
    # The controller's own contact forces carry the weight, as the floor does.
    weight = mujoco.mj_getTotalmass(env.model) * 9.81
    assert sum(w[2] for w in record[-1][1]) == pytest.approx(weight, rel=0.1)
