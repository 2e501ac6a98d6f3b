import numpy as np
import pytest

from fallsafe.bodies import coman
from fallsafe.errors import FallsafeError
from fallsafe.learn.push_sampling import AdaptivePushSampler
from fallsafe.sim import Push
from fallsafe.tasks.coman_balance import ACTION_NAMES, TARGET_JOINTS, TORQUE_JOINTS, ComanBalance


@pytest.mark.parametrize("entry", range(len(ACTION_NAMES)))
def test_each_action_entry_reaches_the_joint_it_names(entry):
    env = ComanBalance(model_based="none")
    env.reset(seed=0)
    base_targets, base_torques = env.compose(np.zeros(12))
    action = np.zeros(12)
    action[entry] = 0.5
    targets, torques = env.compose(action)
    joint = coman.JOINTS.index(ACTION_NAMES[entry])
    if ACTION_NAMES[entry] in TORQUE_JOINTS:
        changed = np.flatnonzero(torques != base_torques)
        assert changed.tolist() == [joint]
        assert torques[joint] - base_torques[joint] == pytest.approx(0.5 * env.torque_scale)
        np.testing.assert_array_equal(targets, base_targets)
    else:
        assert ACTION_NAMES[entry] in TARGET_JOINTS
        changed = np.flatnonzero(targets != base_targets)
        assert changed.tolist() == [joint]
        assert targets[joint] - base_targets[joint] == pytest.approx(0.5 * env.target_scale)
        np.testing.assert_array_equal(torques, base_torques)


def test_motor_and_servo_controls_carry_the_composition():
    env = ComanBalance()
    env.reset(seed=0)
    env.data.qvel[0] = 0.2  # moving forward: the LQR answers
    action = np.linspace(-1, 1, 12)
    env.set_control(action)
    targets, torques = env.compose(action)
    n = len(coman.JOINTS)
    np.testing.assert_allclose(env.data.ctrl[:n], torques)
    np.testing.assert_allclose(env.data.ctrl[n:], targets)
    assert np.abs(env.model_torque()).max() > 1.0


def _survives(env, direction, magnitude):
    obs, _ = env.reset(seed=0, options={"pushes": [Push("torso", direction, magnitude, 0.2, 0.5)]})
    while True:
        obs, _, terminated, truncated, _ = env.step(np.zeros(12))
        if terminated or truncated:
            return not terminated


def test_lqr_stands_and_recovers_where_pd_alone_cannot():
    assert _survives(ComanBalance(model_based="lqr"), np.pi, 20.0)
    assert not _survives(ComanBalance(model_based="none"), np.pi, 0.0)


def test_a_step_saves_a_forward_push_the_lqr_alone_cannot():
    assert not _survives(ComanBalance(model_based="lqr", episode_seconds=1.5), 0.0, 110.0)
    env = ComanBalance(model_based="stepping", episode_seconds=1.5)
    env.reset(seed=0, options={"pushes": [Push("torso", 0.0, 110.0, 0.2, 0.5)]})
    feet = env.data.site_xpos[env._foot_sites].copy()
    lifted, lowest = 0.0, env.data.subtree_com[env._pelvis, 2]
    while True:
        _, _, terminated, truncated, _ = env.step(np.zeros(12))
        if terminated or truncated:
            break
        if env.stepper.plan is not None:
            swing = env.stepper.plan.side
            lifted = max(lifted, env.data.site_xpos[env._foot_sites[2 * swing], 2])
            lowest = min(lowest, env.data.subtree_com[env._pelvis, 2])
            # The whole-body controller drives every joint within its torque limit.
            assert env._whole_body_on
            assert np.all(np.abs(env.model_torque()) <= env._torque_limit + 1e-6)
    assert truncated and not terminated  # still standing at the episode's end
    first = env.stepper.steps[0]
    assert lifted > 0.02  # the swing foot left the floor
    moved = env.data.site_xpos[env._foot_sites[2 * first.side]] - feet[2 * first.side]
    assert moved[0] > 0.1  # and came down ahead
    assert lowest > env._com_height - 0.04  # the stance leg holds the COM up
    # A new episode starts on both feet, the LQR in charge, no step planned.
    env.reset(seed=1)
    assert env.stepper.steps == [] and env.stepper.plan is None and not env._whole_body_on
    targets, _ = env.compose(np.zeros(12))
    np.testing.assert_array_equal(targets, env._stand_targets)


def test_a_push_the_lqr_can_take_needs_no_step():
    env = ComanBalance(model_based="stepping", episode_seconds=1.5)
    assert _survives(env, 0.0, 50.0) and env.stepper.steps == []


@pytest.mark.parametrize("option", ["step_trigger", "takeover_margin"])
def test_stepping_margins_must_not_be_negative(option):
    with pytest.raises(FallsafeError, match=f"{option} -0.1 m"):
        ComanBalance(model_based="stepping", **{option: -0.1})


def test_episodes_report_to_the_sampler():
    sampler = AdaptivePushSampler(8, 5.0, 1.0, 51.0, 0.8, 1.1, update_every=1)
    env = ComanBalance(push_sampler=sampler, episode_seconds=1.0)
    env.reset(seed=3)
    (push,) = env.pushes
    assert 4.0 <= push.magnitude <= 5.5 and push.duration == 0.2
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(12))
        if terminated or truncated:
            break
    assert truncated and "thesis_reward" in info
    sampler.end_iteration()
    assert sampler.radii[sampler.nearest_vertex(push.direction)] > 5.0  # one success
