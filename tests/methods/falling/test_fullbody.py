import dataclasses

import numpy as np
import pytest

from fallsafe.bodies import bioloid
from fallsafe.methods.falling.fullbody import SCENARIOS, FullBodyFall
from fallsafe.methods.falling.ik import SAGITTAL_JOINTS, StopperIK
from fallsafe.methods.falling.planner import DynamicProgrammingPlanner


@pytest.fixture(scope="module")
def robot():
    model = bioloid.build()
    return model, bioloid.stand_qpos(model)


TIPS = [("left_hand", "right_hand"), ("left_knee", "right_knee"), ("head",)]


@pytest.mark.parametrize("tip", TIPS)
def test_ik_realises_the_stopper_geometry(robot, tip):
    model, q = robot
    ik = StopperIK(model)
    pivot = tuple(model.site(s).id for s in ("left_toe", "right_toe"))
    tips = tuple(model.site(s).id for s in tip)
    leg, theta2, r2 = ik.geometry(q, pivot, tips)
    goal = (leg - 0.01, theta2 - 0.2, r2 * 0.9)
    solution = ik.solve(q, pivot, tips, *goal)
    assert solution.error < 2e-3
    got = ik.geometry(solution.qpos, pivot, tips)
    assert got[0] == pytest.approx(goal[0], abs=2e-3)
    assert np.angle(np.exp(1j * (got[1] - goal[1]))) == pytest.approx(0.0, abs=0.03)
    assert got[2] == pytest.approx(goal[2], abs=2e-3)
    # only the sagittal joints move; the floating base stays where it was
    moved = {
        model.joint(j).name
        for j in range(model.njnt)
        if not np.allclose(solution.qpos[model.jnt_qposadr[j]], q[model.jnt_qposadr[j]])
    }
    assert moved <= set(SAGITTAL_JOINTS)  # fmt: skip
    assert set(solution.targets) == set(SAGITTAL_JOINTS)


def test_ik_gives_up_early_on_an_unreachable_stopper_with_the_best_pose_met(robot):
    model, q = robot
    ik = StopperIK(model, max_iterations=40)
    pivot = tuple(model.site(s).id for s in ("left_toe", "right_toe"))
    tips = tuple(model.site(s).id for s in TIPS[0])
    leg, theta2, r2 = ik.geometry(q, pivot, tips)
    solution = ik.solve(q, pivot, tips, leg, theta2, 3.0 * r2)  # arms three times as long
    assert solution.error > 0.05 and solution.iterations < 40
    # The reported error is the returned pose's own.
    got_leg, got_theta2, got_r2 = ik.geometry(solution.qpos, pivot, tips)
    # The residual's norm does not depend on the leg's direction.
    reach = np.hypot(got_r2 * np.cos(got_theta2) - 3.0 * r2 * np.cos(theta2),
                     got_r2 * np.sin(got_theta2) - 3.0 * r2 * np.sin(theta2))  # fmt: skip
    assert np.hypot(reach, got_leg - leg) == pytest.approx(solution.error, abs=1e-6)


def test_abstract_state_of_the_standing_robot():
    fall = FullBodyFall(SCENARIOS["two_feet"])
    import mujoco

    d = mujoco.MjData(fall.model)
    d.qpos[:] = bioloid.stand_qpos(fall.model)
    mujoco.mj_forward(fall.model, d)
    s = fall.abstract_state(d, 0, 0)
    assert s.theta < 0  # the COM stands behind the toes it would tip over
    assert 0.17 < s.r < 0.21 and s.theta_dot == pytest.approx(0.0, abs=1e-9)
    assert not fall.tipping(d)


def test_unpushed_stance_does_not_fall_and_a_push_fells_it():
    calm = dataclasses.replace(SCENARIOS["two_feet"], push_N=0.0)
    still = FullBodyFall(calm, duration=1.0).run(None)
    assert still.contacts == [] and still.damage < 0.02
    assert still.peak_head_acceleration_g < 1.5
    fallen = FullBodyFall(SCENARIOS["leaning"], duration=1.5).run(None)
    assert fallen.damage > 0.5 and fallen.max_impulse > 0.5
    assert fallen.peak_head_acceleration_g > 5


def test_planned_fall_is_softer_than_the_unplanned_one():
    scenario = SCENARIOS["leaning"]
    planner = DynamicProgrammingPlanner()
    fall = FullBodyFall(scenario, duration=1.5)
    unplanned = fall.run(None)
    planned = fall.run(planner.act, "dp")
    assert planned.decisions and planned.ik_ms
    assert planned.max_impulse < unplanned.max_impulse
    assert planned.peak_head_acceleration_g < unplanned.peak_head_acceleration_g


def test_the_shipped_policy_falls_softer_than_no_plan_from_two_feet():
    from fallsafe.methods.falling.abstract import AbstractFallModel
    from fallsafe.methods.falling.mixture import MixtureOfActorCritics
    from fallsafe.policies import shipped

    model, net = AbstractFallModel(), MixtureOfActorCritics.load(shipped("falling/mixture"))

    def policy(state):
        contact, action, _ = net.act(net.observe(state, model), model.graph[state.contact])
        return contact, action

    fall = FullBodyFall(SCENARIOS["two_feet"], model)
    unplanned, planned = fall.run(None), fall.run(policy, "policy")
    # The first decision waits for the COM to pass the toes, in the policy's own states.
    assert planned.decisions[0]["state"][0] >= 0.0
    assert planned.max_impulse < unplanned.max_impulse
    assert planned.peak_head_acceleration_g < unplanned.peak_head_acceleration_g
