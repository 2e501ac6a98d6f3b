import numpy as np
import pytest

from fallsafe.control.stepping import (
    CapturePointStepper,
    StepPlan,
    capture_point,
    predicted_capture_point,
)

# Left toe, left heel, right toe, right heel; the feet's centres; the ankles.
FEET_POINTS = np.array([[0.13, 0.07], [-0.07, 0.07], [0.13, -0.07], [-0.07, -0.07]])
CENTRES = np.array([[0.03, 0.07], [0.03, -0.07]])
ANKLES = np.array([[0.0, 0.07, 0.09], [0.0, -0.07, 0.09]])


def test_capture_point_and_its_divergence():
    omega = np.sqrt(9.81 / 0.5)
    xi = capture_point(np.array([0.0, 0.0]), np.array([0.5, 0.0]), 0.5)
    assert xi[0] == pytest.approx(0.5 / omega)
    later = predicted_capture_point(xi, np.zeros(2), 0.5, 0.3)
    assert later[0] == pytest.approx(xi[0] * np.exp(omega * 0.3))
    # On the capture point itself the centre of pressure holds it still.
    np.testing.assert_allclose(predicted_capture_point(xi, xi, 0.5, 1.0), xi)


def test_stepper_steps_only_when_the_capture_point_leaves_the_feet():
    stepper = CapturePointStepper(com_height=0.5)
    feet_points = np.array([[0.13, 0.07], [-0.07, 0.07], [0.13, -0.07], [-0.07, -0.07]])
    centres = np.array([[0.03, 0.07], [0.03, -0.07]])
    ankles = np.array([[0.0, 0.07, 0.09], [0.0, -0.07, 0.09]])
    assert stepper.update(0.0, np.array([0.05, 0.0]), centres, feet_points, ankles) is None
    plan = stepper.update(0.1, np.array([0.2, -0.01]), centres, feet_points, ankles)
    assert plan is not None and plan.side == 1  # to the right: the right foot swings
    assert 0.0 < plan.target[0] - ankles[1, 0] <= stepper.max_step
    assert -0.07 - stepper.max_width <= plan.target[1] <= -0.07
    mid = stepper.swing_ankle(0.1 + stepper.swing_time / 2)
    assert mid[2] == pytest.approx(0.09 + stepper.lift)
    assert (
        stepper.update(0.1 + stepper.swing_time, np.zeros(2), centres, feet_points, ankles) is None
    )  # touched down


def test_a_closing_step_brings_the_trailing_foot_beside_the_leading_one():
    stepper = CapturePointStepper(com_height=0.5)
    # Left toe, left heel, right toe, right heel, as the task gives them.
    feet_points = np.array([[0.13, 0.07], [-0.07, 0.07], [0.43, -0.13], [0.23, -0.13]])
    centres = np.array([[0.03, 0.07], [0.33, -0.13]])  # the right foot stepped 0.3 ahead
    ankles = np.array([[0.0, 0.07, 0.09], [0.3, -0.13, 0.09]])
    capture_behind = np.array([0.2, -0.03])
    # No step taken yet: feet apart alone do not make the stepper move.
    assert stepper.update(0.0, capture_behind, centres, feet_points, ankles) is None
    stepper.steps.append(StepPlan(1, -1.0, ankles[1], ankles[1]))  # the right foot's step
    # The capture point still behind the leading foot's centre: stay in the long stance.
    assert stepper.update(0.0, capture_behind, centres, feet_points, ankles) is None
    plan = stepper.update(0.0, np.array([0.35, -0.03]), centres, feet_points, ankles)
    assert plan is not None and plan.side == 0
    assert plan.target[0] == pytest.approx(0.3) and plan.target[1] == pytest.approx(0.07)


def test_after_a_backward_step_the_closing_step_waits_for_the_capture_point_behind():
    stepper = CapturePointStepper(com_height=0.5)
    feet_points = np.array([[0.13, 0.07], [-0.07, 0.07], [-0.17, -0.13], [-0.37, -0.13]])
    centres = np.array([[0.03, 0.07], [-0.27, -0.13]])  # the right foot stepped 0.3 back
    ankles = np.array([[0.0, 0.07, 0.09], [-0.3, -0.13, 0.09]])
    stepper.steps.append(StepPlan(1, -1.0, ankles[1], ankles[1]))
    # The capture point between the feet: not yet past the foot that stepped back.
    assert stepper.update(0.0, np.array([-0.15, -0.03]), centres, feet_points, ankles) is None
    plan = stepper.update(0.0, np.array([-0.3, -0.03]), centres, feet_points, ankles)
    assert plan is not None and plan.side == 0  # the left foot comes back beside it
    assert plan.target[0] == pytest.approx(-0.3)


def test_the_landing_point_follows_the_capture_point_early_in_the_swing():
    stepper = CapturePointStepper(com_height=0.5, pressure_reach=0.7)
    plan = stepper.update(0.0, np.array([0.14, 0.0]), CENTRES, FEET_POINTS, ANKLES)
    assert plan is not None and not plan.closing
    first = plan.target.copy()
    # The push goes on: the capture point runs further ahead, so does the landing.
    early = 0.3 * stepper.swing_time
    stepper.adjust(early, np.array([0.17, 0.0]), CENTRES, FEET_POINTS, ANKLES)
    assert plan.target[0] > first[0] + 0.01
    assert plan.target[0] - ANKLES[1, 0] <= stepper.max_step
    assert plan.target[2] == first[2]  # the ankle's height is the stepper's, not moved
    # Late in the swing the landing point holds, wherever the capture point goes.
    held = plan.target.copy()
    late = (stepper.adjust_until + 0.1) * stepper.swing_time
    stepper.adjust(late, np.array([0.1, 0.0]), CENTRES, FEET_POINTS, ANKLES)
    np.testing.assert_array_equal(plan.target, held)


def test_touch_down_ends_the_swing_where_the_foot_landed():
    stepper = CapturePointStepper(com_height=0.5)
    plan = stepper.update(0.0, np.array([0.2, 0.0]), CENTRES, FEET_POINTS, ANKLES)
    landed = np.array([0.15, plan.target[1], 0.09])
    stepper.touch_down(0.6 * stepper.swing_time, landed)
    assert stepper.plan is None and stepper.steps == [plan]
    np.testing.assert_array_equal(plan.target, landed)  # the step records where it landed
    assert stepper.swing_ankle(0.7 * stepper.swing_time) is None


def test_a_closing_step_keeps_its_landing_point():
    stepper = CapturePointStepper(com_height=0.5)
    feet_points = np.array([[0.13, 0.07], [-0.07, 0.07], [0.43, -0.13], [0.23, -0.13]])
    centres = np.array([[0.03, 0.07], [0.33, -0.13]])
    ankles = np.array([[0.0, 0.07, 0.09], [0.3, -0.13, 0.09]])
    stepper.steps.append(StepPlan(1, -1.0, ankles[1], ankles[1]))
    plan = stepper.update(0.0, np.array([0.35, -0.03]), centres, feet_points, ankles)
    assert plan is not None and plan.closing
    held = plan.target.copy()
    stepper.adjust(0.01, np.array([0.6, -0.03]), centres, feet_points, ankles)
    np.testing.assert_array_equal(plan.target, held)
