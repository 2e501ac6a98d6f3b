import gymnasium as gym
import numpy as np
import pytest

import fallsafe.tasks  # noqa: F401  (registers the ids)
from fallsafe.bodies import human
from fallsafe.errors import FallsafeError
from fallsafe.tasks import HUMAN_WALK
from fallsafe.tasks.human_walk import HumanWalk


@pytest.fixture()
def env() -> HumanWalk:
    return gym.make(HUMAN_WALK).unwrapped


def test_spaces_and_registration(env):
    assert env.action_space.shape == (23,)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (61,)
    assert env.dt == pytest.approx(0.02)


def test_reference_state_initialisation(env):
    """Starts in the reference pose at a random phase, the lower sole on the floor,
    moving at the reference's speed; the pose term is then near its maximum."""
    env.init_noise = 0.0
    phases = []
    for seed in range(3):
        env.reset(seed=seed)
        phases.append(env.phase0)
        q = env.data.qpos[env.qadr]
        assert np.allclose(q, np.clip(env.gait.pose(env.phase0), *env.ranges.T))
        soles = env.data.geom_xpos[env.sole_geoms, 2] - env.model.geom_size[env.sole_geoms, 0]
        assert soles.min() == pytest.approx(1e-3, abs=1e-6)
        assert env.data.qvel[0] == pytest.approx(env.gait.speed)
        assert env.reward_terms()["pose"] > 0.99
    assert len(set(phases)) == 3


def test_same_seed_same_episode(env):
    a = [env.reset(seed=4)[0]] + [env.step(np.full(23, 0.1))[0] for _ in range(5)]
    b = [env.reset(seed=4)[0]] + [env.step(np.full(23, 0.1))[0] for _ in range(5)]
    assert np.array_equal(np.array(a), np.array(b))


def test_one_training_push_per_episode_in_the_thesis_ranges(env):
    for seed in range(20):
        env.reset(seed=seed)
        (push,) = env.pushes
        assert push.body == human.PELVIS and push.duration == 0.05
        assert 0.0 <= push.magnitude <= 800.0
        assert -np.pi / 2 <= push.direction <= np.pi / 2
        assert 1.0 <= push.onset <= env.episode_seconds - 1.0


def test_observation_is_40_ms_late(env):
    """With the default 40 ms sensing delay, the observation is the state two steps ago."""
    env.push_max = 0.0
    obs, _ = env.reset(seed=1)
    seen, truth = [obs], [env.observe()]
    for _ in range(6):
        seen.append(env.step(np.zeros(23))[0])
        truth.append(env.observe())
    assert np.allclose(seen[2:], truth[:-2])
    assert not np.allclose(seen[3], truth[3])


def test_actions_offset_the_reference_targets(env):
    env.reset(seed=0)
    env.set_control(np.zeros(23))
    reference = env.data.ctrl.copy()
    env.set_control(np.full(23, 0.2))
    shift = env.data.ctrl - reference
    free = (reference + 0.1 < env.ranges[:, 1]) & (reference + 0.1 > env.ranges[:, 0])
    assert np.allclose(shift[free], 0.2 * env.action_scale)


def test_falling_ends_the_episode_and_rewards_are_bounded(env):
    env.push_max = 0.0
    env.reset(seed=0)
    rewards, done, steps = [], False, 0
    rng = np.random.default_rng(0)
    while not done and steps < 500:
        _, r, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 23))
        rewards.append(r)
        done, steps = terminated or truncated, steps + 1
    assert terminated, "random actions should topple the human"
    pelvis = env.data.xpos[env.pelvis]
    tilt = np.degrees(np.arccos(env.data.xmat[env.pelvis, 8]))
    assert pelvis[2] < 0.6 * env.shape.hip_height or tilt > 60
    assert all(0.0 <= r <= 7.505 for r in rewards)


def test_body_sampling_draws_people_and_shows_them(env):
    env.body_sampling = "train"
    figures, seen = [], []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        figures.append(env.shape)
        seen.append(obs[-4:])
        assert env.model.body_subtreemass[0] == pytest.approx(env.shape.mass)
    assert len({f.height for f in figures}) == 3
    assert not np.allclose(seen[0], seen[1])
    assert np.all(np.abs(np.array(seen)) <= 1.0 + 1e-9)  # normalised to the training range


def test_hidden_parameters_reach_the_model():
    env = HumanWalk(params={"joint_damping": 0.6, "pd_kp": 700.0, "torque_limit": 130.0})
    env.reset(seed=0)
    assert np.allclose(env.model.dof_damping[env.dadr], 0.6)
    assert np.allclose(env.model.actuator_gainprm[:, 0], 700.0)
    assert np.allclose(env.torque_limit, 130.0)


def test_a_person_fills_what_params_leave_unnamed():
    env = HumanWalk(person={"torque_limit": 120.0, "pd_kp": 550.0}, body_sampling="train")
    env.reset(seed=0)
    assert np.allclose(env.torque_limit, 120.0)  # drawn bodies keep the person's dynamics
    assert np.allclose(env.model.actuator_gainprm[:, 0], 550.0)
    env.reset(seed=1, options={"params": {"height": 1.6, "pd_kp": 700.0}})
    assert np.allclose(env.torque_limit, 120.0)
    assert np.allclose(env.model.actuator_gainprm[:, 0], 700.0)
    assert HumanWalk().params["torque_limit"] == 150.0  # no person: the human's defaults
    with pytest.raises(FallsafeError, match="torque_limit"):
        HumanWalk(person={"torque_limit": 1e5})


def test_bad_arguments_are_named():
    with pytest.raises(FallsafeError, match="body_sampling"):
        HumanWalk(body_sampling="everyone")
    with pytest.raises(FallsafeError, match="pd_kp"):
        HumanWalk(params={"pd_kp": 1e6})
    with pytest.raises(FallsafeError, match="unknown parameter"):
        HumanWalk(params={"leg_mass": 3.0})


def test_extended_observation_adds_phase_angle_and_the_previous_action():
    env = HumanWalk(extended_observation=True, push_max=0.0)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (85,)
    assert np.allclose(obs[-23:], 0.0)
    action = np.linspace(-1, 1, 23)
    env.step(action)
    truth = env.observe()
    assert np.allclose(truth[-23:], action)
    sin, cos = truth[52:54]  # after joints (46), COM and pelvis velocities (6)
    assert np.arctan2(sin, cos) % (2 * np.pi) == pytest.approx(2 * np.pi * env.phase)


def _record(env, speeds_before: float, speed_after: float, stride: float, onset=2.0, turn_deg=0.0):
    """A synthetic gait record at 50 Hz: speed before and after the push at `onset`, left
    touchdowns (after 0.3 s in the air) every `stride` s, heading turned after the push."""
    from fallsafe.sim.push import Push

    env.pushes = [Push("pelvis", 0.0, 100.0, 0.05, onset)]
    t = np.round(np.arange(0.02, 5.0, 0.02), 3)
    strikes = np.arange(0.5, 5.0, stride)
    contact = np.array([any(0.0 <= x - s < stride - 0.3 for s in strikes) for x in t])
    speed = np.where(t < onset, speeds_before, speed_after)
    yaw = np.where(t < onset, 0.0, np.radians(turn_deg))
    env._gait_record = list(
        zip(t.tolist(), speed.tolist(), contact.tolist(), yaw.tolist(), strict=True)
    )


def test_steady_survival_needs_the_pre_push_speed_and_heading_back():
    env = HumanWalk(push_max=0.0)
    period = env.gait.period
    _record(env, 1.2, 1.15, period)
    assert env.recovered()
    _record(env, 1.2, 0.6, period)  # walks on at half speed
    assert not env.recovered()
    _record(env, 1.2, 1.2, 0.7 * period)
    assert np.allclose(np.diff(env.left_heel_strikes()), 0.7 * period, atol=0.021)
    _record(env, 1.2, 1.2, period, turn_deg=55.0)  # took the push by turning toward it
    assert not env.recovered()
    _record(env, 1.2, 1.2, period, turn_deg=-20.0)
    assert env.recovered()
    env.survival = "upright"
    assert env.recovered()


def test_a_walk_after_a_small_push_is_steady():
    from fallsafe.evaluate.gait import observation_options
    from fallsafe.learn.policy import load_policy
    from fallsafe.policies import shipped
    from fallsafe.sim.push import Push

    policy = load_policy(shipped("walking/human"))
    options = observation_options(str(shipped("walking/human")))
    env = HumanWalk(push_max=0.0, random_phase=False, init_noise=0.0, **options)
    obs, _ = env.reset(seed=0, options={"pushes": [Push("pelvis", 0.0, 50.0, 0.05, 1.5)]})
    while env.data.time < 5.0:
        obs, _, fallen, _, _ = env.step(policy.act(obs))
        assert not fallen
    assert env.recovered()
    assert len(env.left_heel_strikes()) >= 3


def test_human_strength_profile_scales_each_joint_type():
    from fallsafe.bodies import human

    env = HumanWalk(push_max=0.0, joint_strength="human")
    for _ in range(2):  # a new body's figures: the profile applies once, not compounded
        env.reset(seed=0, options={"params": {"mass": 60.0}})
        m = env.model
        for name in ("left_ankle_inversion", "right_hip_flexion", "waist_yaw"):
            limit = m.jnt_actfrcrange[m.joint(name).id, 1]
            assert limit == pytest.approx(150.0 * human.STRENGTH[human.joint_type(name)])
    with pytest.raises(FallsafeError, match="joint_strength"):
        HumanWalk(joint_strength="strong")


def test_training_pushes_follow_a_given_boundary():
    boundary = {"directions_deg": [0, 90, 180, 270], "max_force_N": [400, 200, 300, 100]}
    env = HumanWalk(push_boundary=boundary, push_scale=(0.5, 1.5), push_sector_deg=(0, 360))
    for seed in range(30):
        env.reset(seed=seed)
        (push,) = env.pushes
        angle = np.degrees(push.direction) % 360.0
        # the boundary's force in that direction, interpolated around the circle
        edge = np.interp(angle, [0, 90, 180, 270, 360], [400, 200, 300, 100, 400])
        assert 0.5 * edge - 1e-9 <= push.magnitude <= 1.5 * edge + 1e-9
    env.reset(seed=0)
    # a push toward 315 deg lies between 270 deg's 100 N and 0 deg's 400 N
    env.push_sector_deg = (315.0, 315.0)
    env.push_scale = (1.0, 1.0)
    env.reset(seed=1)
    assert env.pushes[0].magnitude == pytest.approx(250.0)


def test_bad_push_boundaries_are_named():
    with pytest.raises(FallsafeError, match="directions_deg"):
        HumanWalk(push_boundary={"max_force_N": [1, 2, 3]})
    with pytest.raises(FallsafeError, match="gap over 180"):
        HumanWalk(push_boundary={"directions_deg": [0, 45, 90], "max_force_N": [1, 2, 3]})
    with pytest.raises(FallsafeError, match="forces"):
        HumanWalk(push_boundary={"directions_deg": [0, 120, 240], "max_force_N": [1, -2, 3]})
    with pytest.raises(FallsafeError, match="push_scale"):
        HumanWalk(push_scale=(1.2, 0.8))
