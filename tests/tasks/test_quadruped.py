import gymnasium as gym
import mujoco
import numpy as np
import pytest

import fallsafe  # noqa: F401  registers the ids
from fallsafe.tasks import ALIENGO_WALK, QUADRUPED_IN_PLACE, QUADRUPED_WALK


@pytest.mark.parametrize(
    "task, size", [(QUADRUPED_IN_PLACE, 23), (QUADRUPED_WALK, 23), (ALIENGO_WALK, 39)]
)
def test_the_reference_trot_keeps_the_quadruped_up_for_a_whole_episode(task, size):
    env = gym.make(task)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (size,) and env.action_space.shape == (12,)
    steps, fell = 0, False
    while True:
        obs, reward, terminated, truncated, info = env.step(np.zeros(12, dtype=np.float32))
        steps += 1
        fell |= terminated
        if terminated or truncated:
            break
    assert not fell and steps == 200  # 10 s at 20 Hz
    assert np.isfinite(obs).all()
    phase = env.unwrapped.phase()
    if size == 23:  # the A1's tasks observe the phase, the Aliengo its sine and cosine
        assert obs[-1] == pytest.approx(phase, abs=0.05)
    else:
        assert obs[-2:] == pytest.approx(
            [np.sin(2 * np.pi * phase), np.cos(2 * np.pi * phase)], abs=0.3
        )


def test_the_reference_lifts_diagonal_pairs_in_turn():
    env = gym.make(QUADRUPED_IN_PLACE).unwrapped
    env.reset(seed=0)
    lift = np.array([env.reference_feet(t)[:, 2] for t in np.arange(0, 0.5, 0.025)])
    fr, fl, rr, rl = lift.T
    np.testing.assert_allclose(fr, rl)
    np.testing.assert_allclose(fl, rr)
    assert (fr * fl == 0).all() and fr.max() == pytest.approx(0.05, rel=0.05)
    # The walking reference swings each foot forward while it is lifted.
    walk = gym.make(QUADRUPED_WALK).unwrapped
    walk.reset(seed=0)
    t = np.arange(0, 0.5, 0.01)
    x = np.array([walk.reference_feet(s)[0, 0] for s in t])
    z = np.array([walk.reference_feet(s)[0, 2] for s in t])
    assert (np.diff(x)[z[:-1] > 0.01] > 0).all()


def test_residual_actions_move_the_feet():
    env = gym.make(QUADRUPED_IN_PLACE).unwrapped
    env.reset(seed=0)
    env.step(np.zeros(12))
    still = env.data.ctrl.copy()
    env.reset(seed=0)
    forward = np.tile([1.0, 0.0, 0.0], 4)
    env.step(forward)
    moved = env.data.ctrl.copy()
    assert not np.allclose(still, moved)
    # Feet moved forward: the hips swing forward (smaller hip angles).
    assert (moved[1::3] < still[1::3]).all()


def test_the_sensing_delay_is_kept_within_a_control_step():
    env = gym.make(QUADRUPED_IN_PLACE).unwrapped
    env.reset(seed=0, options={"params": {"sensor_delay": 0.024}})
    history = []
    for _ in range(5):
        obs, *_ = env.step(np.zeros(12))
        history.append((obs, env.data.qpos.copy()))
    # The observed joint angles lag the true ones by 12 physics steps (24 ms), not 25.
    env2 = gym.make(QUADRUPED_IN_PLACE).unwrapped
    env2.reset(seed=0)
    for _ in range(4):
        env2.step(np.zeros(12))
    env2.set_control(np.zeros(12))
    mujoco.mj_step(env2.model, env2.data, 25 - 12)
    np.testing.assert_allclose(history[4][0][6:18], env2.observe()[6:18], atol=1e-5)


def _rollout(env, params, steps=40):
    env.reset(seed=0, options={"params": params})
    states = []
    for _ in range(steps):
        env.step(np.zeros(12))
        states.append(env.data.qpos.copy())
    return np.array(states)


@pytest.mark.parametrize(
    "task, observable, hidden", [(QUADRUPED_WALK, 5, 5), (ALIENGO_WALK, 17, 10)]
)
def test_transfer_ranges_every_parameter_acts_and_testing_lies_outside_training(
    task, observable, hidden
):
    env = gym.make(task, init_noise=0.0).unwrapped
    space = env.parameter_space()
    assert len(space.subset(True)) == observable and len(space.names) == observable + hidden
    nominal = _rollout(env, {})
    for name in space.names:
        train, test = space.train[name], space.test[name]
        if not space.get(name).observable:
            assert test.high < train.low or test.low > train.high, name
        if name == "sensor_delay":
            continue  # changes what is observed, not the motion
        # A higher torque limit than the nominal one may never be reached: test the lower.
        changed = _rollout(env, {name: test.low if name == "torque_limit" else test.high})
        assert np.abs(changed - nominal).max() > 1e-4, name


def test_observed_parameters_are_appended_and_a_restored_state_replays():
    env = gym.make(QUADRUPED_WALK, observed=["kp", "friction"]).unwrapped
    obs, _ = env.reset(seed=0, options={"params": {"kp": 90.0, "friction": 0.9}})
    assert obs.shape == (25,) and env.observation_space.shape == (25,)
    np.testing.assert_allclose(obs[-2:], [1.0, 0.0], atol=1e-6)  # kp at the top of 40-90
    for _ in range(3):
        env.step(np.zeros(12))
    qpos, qvel, time = env.data.qpos.copy(), env.data.qvel.copy(), env.data.time
    after = [env.step(np.full(12, 0.3))[0] for _ in range(3)]
    restored = env.restore_state(qpos, qvel, time)
    assert restored.shape == (25,)
    again = [env.step(np.full(12, 0.3))[0] for _ in range(3)]
    np.testing.assert_allclose(again, after, atol=1e-6)


def test_a_policy_can_be_told_other_values_than_the_simulated_ones():
    told = {"torso_mass": 4.0}
    env = gym.make(QUADRUPED_WALK, observed=["torso_mass"], told=told).unwrapped
    obs, _ = env.reset(seed=0, options={"params": {"torso_mass": 6.5}})
    assert obs[-1] == pytest.approx(-1.0)  # told 4.0, the bottom of 4.0-6.5
    assert env.model.body("torso").mass[0] == pytest.approx(6.5)  # simulated as it is


def test_another_contact_model_changes_the_motion():
    plain = gym.make(QUADRUPED_WALK).unwrapped
    other = gym.make(
        QUADRUPED_WALK, elliptic_cones=True, floor_solimp=[0.8, 0.99, 0.003, 0.5, 3]
    ).unwrapped
    assert other.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert np.abs(_rollout(plain, {}) - _rollout(other, {})).max() > 1e-3


def test_following_the_reference_trot_earns_the_tracking_term():
    """The zero residual follows the trot within the servos' lag and sag; feet held 5 cm
    to the left of the reference score far less."""
    env = gym.make(QUADRUPED_IN_PLACE, init_noise=0.0).unwrapped
    scores = []
    for left in (0.0, 1.0):
        env.reset(seed=0)
        tracking = []
        for _ in range(60):
            _, _, terminated, _, info = env.step(np.tile([0.0, left, 0.0], 4))
            tracking.append(info["tracking"])
            assert not terminated
        scores.append(np.mean(tracking))
    following, shifted = scores
    assert following > 0.1
    assert shifted < 0.5 * following


def test_feet_in_contact_reads_the_contacts_of_each_foot_with_the_floor():
    env = gym.make(QUADRUPED_IN_PLACE).unwrapped
    env.reset(seed=0)
    seen = set()
    for _ in range(20):  # a whole cycle: each diagonal pair lifts in turn
        env.step(np.zeros(12))
        d, m = env.data, env.model
        expected = np.zeros(4)
        for c in d.contact[: d.ncon]:
            pair = {m.geom(int(c.geom1)).name, m.geom(int(c.geom2)).name}
            for k, leg in enumerate(("FR", "FL", "RR", "RL")):
                expected[k] += pair == {f"{leg}_foot", "floor"}
        touching = env.feet_in_contact()
        np.testing.assert_array_equal(touching, expected > 0)
        seen.add(tuple(touching))
    assert (1, 1, 1, 1) in seen and len(seen) > 1


@pytest.mark.parametrize("task", [QUADRUPED_WALK, ALIENGO_WALK])
def test_the_reference_joints_are_the_ik_of_the_reference_feet_at_any_time(task):
    env = gym.make(task).unwrapped
    env.reset(seed=0)
    period = 1.0 / env.frequency
    for t in (0.0, 0.0137, 0.3, 1.7311):
        direct = env._legs.inverse(env._stand_feet + env.reference_feet(t)).reshape(12)
        for later in (t, t + period, t + 7 * period):  # the same phase, cycles apart
            np.testing.assert_allclose(env.reference_joints(later), direct, atol=1e-6)
    assert not env.reference_joints(0.3).flags.writeable
    before = env.reference_joints(0.1).copy()
    env.amplitude *= 0.5  # other figures, another gait
    assert not np.allclose(env.reference_joints(0.1), before)
