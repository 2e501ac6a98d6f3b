import mujoco
import numpy as np
import pytest

from fallsafe.bodies import quadruped
from fallsafe.control.leg_ik import Leg


def _legs():
    return {
        leg: Leg(
            quadruped.THIGH_OFFSET,
            quadruped.THIGH_LENGTH,
            quadruped.CALF_LENGTH,
            quadruped.leg_side(leg),
        )
        for leg in quadruped.LEGS
    }


def test_forward_kinematics_matches_the_simulated_robot():
    model = quadruped.build(suspended=True)
    data = mujoco.MjData(model)
    qadr = [model.joint(n).qposadr[0] for n in quadruped.joint_names()]
    rng = np.random.default_rng(0)
    for _ in range(5):
        data.qpos[qadr] = quadruped.stand_pose() + rng.uniform(-0.6, 0.6, 12)
        mujoco.mj_kinematics(model, data)
        for i, (name, leg) in enumerate(_legs().items()):
            foot = data.geom(f"{name}_foot").xpos - data.body(f"{name}_hip").xpos
            np.testing.assert_allclose(
                leg.forward(data.qpos[qadr][3 * i : 3 * i + 3]), foot, atol=1e-9
            )


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_inverse_kinematics_puts_the_foot_where_asked(side):
    leg = Leg(0.08505, 0.2, 0.2, side)
    rng = np.random.default_rng(1)
    q = np.stack(
        [rng.uniform(-0.7, 0.7, 500), rng.uniform(-0.5, 2.0, 500), rng.uniform(-2.6, -0.3, 500)],
        axis=-1,
    )
    feet = leg.forward(q)
    angles = leg.inverse(feet)
    np.testing.assert_allclose(leg.forward(angles), feet, atol=1e-9)
    assert (angles[:, 2] <= 0).all()  # the knee bends one way
    # The standing pose comes back exactly (one solution with the knee folded forward).
    stand = np.asarray(quadruped.STAND)
    np.testing.assert_allclose(leg.inverse(leg.forward(stand)), stand, atol=1e-9)


def test_a_foot_out_of_reach_gets_the_nearest_point_in_that_direction():
    leg = Leg(0.08505, 0.2, 0.2, 1.0)
    far = np.array([0.3, 0.08505, -0.6])
    reached = leg.forward(leg.inverse(far))
    assert np.isfinite(reached).all()
    in_plane = reached - [0, 0.08505, 0]
    assert np.linalg.norm(in_plane) == pytest.approx(0.4, abs=1e-6)
    direction = (far - [0, 0.08505, 0]) / np.linalg.norm(far - [0, 0.08505, 0])
    np.testing.assert_allclose(in_plane / np.linalg.norm(in_plane), direction, atol=1e-6)


def test_legs_solved_together_match_each_leg_alone():
    legs = _legs()
    sides = np.array([quadruped.leg_side(leg) for leg in quadruped.LEGS])
    together = Leg(quadruped.THIGH_OFFSET, quadruped.THIGH_LENGTH, quadruped.CALF_LENGTH, sides)
    rng = np.random.default_rng(2)
    q = quadruped.stand_pose().reshape(4, 3) + rng.uniform(-0.5, 0.5, (4, 3))
    feet = together.forward(q)
    for i, leg in enumerate(legs.values()):
        np.testing.assert_allclose(feet[i], leg.forward(q[i]), atol=1e-12)
    np.testing.assert_allclose(together.inverse(feet), q, atol=1e-9)
