import numpy as np
import pytest

from fallsafe.bodies import human
from fallsafe.control import ZeroController
from fallsafe.errors import FallsafeError
from fallsafe.evaluate import gait
from fallsafe.evaluate.config import RegionConfig
from fallsafe.evaluate.region import make_agent, push_onset
from fallsafe.tasks.human_walk import HumanWalk

DT, PERIOD = 0.02, 1.0


def _synthetic_walk(seconds: float = 8.0, speed: float = 1.2, scuff: bool = False) -> gait.Walk:
    """A walk whose left hip follows sin(2 pi phase), left foot down for phase [0, 0.6),
    right for [0.5, 1.1): heel strikes at whole seconds (left) and half seconds (right).
    With `scuff`, each foot touches the floor again for 0.04 s, 0.12 s after its toe-off."""
    t = np.arange(1, int(seconds / DT) + 1) * DT
    phase = np.round((t / PERIOD) % 1.0, 9) % 1.0
    joints = np.zeros((len(t), len(human.JOINTS)))
    joints[:, human.JOINTS.index("left_hip_flexion")] = np.sin(2 * np.pi * phase)
    joints[:, human.JOINTS.index("left_knee")] = np.cos(2 * np.pi * phase)
    left = phase < 0.6 - 1e-9
    right = ((phase - 0.5) % 1.0) < 0.6 - 1e-9
    if scuff:
        left |= (phase >= 0.72 - 1e-9) & (phase < 0.76 - 1e-9)
        right |= (((phase - 0.5) % 1.0) >= 0.72 - 1e-9) & (((phase - 0.5) % 1.0) < 0.76 - 1e-9)
    com = np.stack([speed * t, np.zeros_like(t), np.full_like(t, 0.9)], axis=1)
    velocity = np.tile([speed, 0.0, 0.0], (len(t), 1))
    feet = np.zeros((len(t), 2, 3))
    return gait.Walk(
        DT,
        t,
        joints,
        10 * np.sin(2 * np.pi * phase),
        np.stack([left, right], 1),
        feet,
        com,
        velocity,
        None,
        phase=phase,
    )


def test_heel_strikes_cycles_and_curve_comparison():
    record = _synthetic_walk()
    strikes = record.heel_strikes(0)
    times = record.time[strikes]
    assert np.allclose(times, np.arange(1.0, 1.0 + len(times))) and len(times) >= 7
    assert np.allclose(record.time[record.heel_strikes(1)], np.arange(0.5, 8.0))
    hip = human.JOINTS.index("left_hip_flexion")
    per_cycle = gait.cycles(record, record.joints[:, [hip]], skip=1)
    assert per_cycle.shape == (len(times) - 2, gait.SAMPLES, 1)
    expected = np.sin(2 * np.pi * np.arange(gait.SAMPLES) / gait.SAMPLES)
    assert np.allclose(per_cycle[:, :, 0], expected, atol=0.02)
    same = gait.compare_curves(per_cycle.mean(0)[:, 0], expected)
    assert same["correlation"] > 0.999 and same["rms_deg"] < 1.0
    shifted = gait.compare_curves(np.roll(expected, 12), expected)
    assert shifted["correlation"] < 0.1 and shifted["rms_deg"] > 40


def test_a_scuff_after_toe_off_is_not_a_heel_strike():
    clean, scuffed = _synthetic_walk(), _synthetic_walk(scuff=True)
    for foot in (0, 1):
        assert np.array_equal(scuffed.heel_strikes(foot), clean.heel_strikes(foot))
    assert gait.spatiotemporal(scuffed)["step_length_m"] == pytest.approx(0.6, rel=0.1)


def test_curves_by_gait_clock_separate_joint_timing_from_foot_timing():
    """Joints exactly on the reference by the clock, but the left foot lands at phase 0.15:
    by clock the curves match, by heel strike they lag, and the landing phase says why."""
    env = HumanWalk(push_max=0.0, random_phase=False)
    record = _synthetic_walk(seconds=10.0)
    late = (record.phase - 0.15) % 1.0
    record.contact[:, 0] = late < 0.6
    for joint in gait.CURVE_JOINTS:
        k = human.JOINTS.index(joint)
        record.joints[:, k] = env.gait.pose(record.phase, (joint,))[:, 0]
    clock = gait.clock_curves(record, env)
    assert all(m["correlation"] > 0.99 for m in clock["metrics"].values())
    assert clock["left_heel_strike_phase"] == pytest.approx(0.15, abs=0.021)  # one sample
    assert clock["left_lift_off_phase"] == pytest.approx(0.75, abs=0.021)
    by_strike = gait.joint_curves(record, env)["metrics"]["left_hip_flexion"]["vs_reference"]
    assert by_strike["correlation"] < 0.9


def test_spatiotemporal_figures():
    st = gait.spatiotemporal(_synthetic_walk(speed=1.2))
    assert st["speed_mps"] == pytest.approx(1.2)
    assert st["cadence_steps_per_min"] == pytest.approx(120.0, rel=0.1)
    assert st["step_length_m"] == pytest.approx(0.6, rel=0.1)


def test_torque_angle_loop_follows_the_cycle():
    loop = gait.torque_angle_loop(_synthetic_walk())
    phase = np.arange(gait.SAMPLES) / gait.SAMPLES
    assert np.allclose(loop["torque_Nm"], 10 * np.sin(2 * np.pi * phase), atol=0.3)
    assert np.allclose(np.radians(loop["angle_deg"]), np.sin(2 * np.pi * phase), atol=0.03)


def test_foot_placement_model_recovers_a_linear_law():
    rng = np.random.default_rng(0)
    steps = [
        {"com": c, "com_velocity": v, "placement": 0.1 + 0.5 * c + 0.3 * v}
        for c, v in rng.uniform(-0.2, 1.5, (20, 2))
    ]
    coef = gait.fit_foot_placement(steps)
    assert np.allclose(coef, [0.1, 0.5, 0.3])
    assert gait.predict_placement(coef, {"com": 0.0, "com_velocity": 1.0}) == pytest.approx(0.4)
    with pytest.raises(FallsafeError, match="at least 4"):
        gait.fit_foot_placement(steps[:3])


def test_a_touchdown_too_short_to_stand_on_is_no_step():
    """Each foot lands 0.6 m ahead of the other; the right foot, in the air from phase
    0.88, touches down for 0.04 s at 0.1, behind the left foot, before its real step at
    0.5: no heel strike, and no step of -0.6 m."""
    record = _synthetic_walk(speed=1.2)
    phase, t = record.phase, record.time
    record.contact[:, 1] = (((phase - 0.5) % 1.0) < 0.38 - 1e-9) | (
        (phase >= 0.1 - 1e-9) & (phase < 0.14 - 1e-9)
    )
    record.feet[:, 0, 0] = 1.2 * np.floor(t + 1e-9)
    record.feet[:, 1, 0] = 1.2 * (np.floor(t - 0.5 + 1e-9) + 0.5)
    assert np.allclose(t[record.heel_strikes(1)] % 1.0, 0.5)
    steps = gait._steps(record)
    assert len(steps) >= 10
    assert all(s["placement"] == pytest.approx(0.6, abs=0.05) for s in steps)


def test_a_rollout_records_contacts_and_falls():
    env = HumanWalk(push_max=0.0, random_phase=False, init_noise=0.0)
    record = gait.walk(env, ZeroController(23), seconds=5.0)
    assert record.fall_time is not None and record.seconds < 5.0  # the bare reference falls
    assert len(record.time) == len(record.joints) == len(record.contact)
    assert record.contact[0].any()  # starts with a foot on the floor
    assert record.joints.shape[1] == 23


def test_region_pushes_at_a_gait_phase():
    config = gait.region_config("zero")
    env = make_agent(config)
    onset = push_onset(env, config)
    assert onset >= config.onset
    env.reset(seed=0)
    assert env.time_at_phase(config.onset_phase, config.onset) == pytest.approx(onset, abs=1e-3)
    phase_at_onset = (onset / env.gait.period) % 1.0
    assert phase_at_onset == pytest.approx(env.gait.swing_phase(0.3), abs=1e-3)
    assert config.onset_phase == pytest.approx(0.66 + 0.3 * 0.34, abs=0.01)
    with pytest.raises(FallsafeError, match="no gait clock"):
        push_onset(make_agent(RegionConfig(onset_phase=0.3)), RegionConfig(onset_phase=0.3))


def test_lift_off_is_the_toe_off_not_a_later_scuff():
    env = HumanWalk(push_max=0.0, random_phase=False)
    clock = gait.clock_curves(_synthetic_walk(seconds=10.0, scuff=True), env)
    assert clock["left_heel_strike_phase"] == pytest.approx(0.0, abs=0.021)
    assert clock["left_lift_off_phase"] == pytest.approx(0.6, abs=0.021)


def test_reference_foot_phases_leave_the_episode_alone():
    env = HumanWalk(push_max=0.0, random_phase=False)
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape))
    before = env.data.qpos.copy(), env.data.xpos.copy()
    gait.reference_foot_phases(env)
    assert np.array_equal(env.data.qpos, before[0]) and np.array_equal(env.data.xpos, before[1])


def test_reference_foot_phases_move_with_the_cycle():
    """Where the reference's joint angles put the left foot down on this body: rolling the
    table a quarter cycle moves both events a quarter cycle earlier."""
    import dataclasses

    env = HumanWalk(push_max=0.0, random_phase=False)
    base = gait.reference_foot_phases(env)
    assert base["heel_strike_phase"] is not None and base["lift_off_phase"] is not None
    assert 0.3 < (base["lift_off_phase"] - base["heel_strike_phase"]) % 1.0 < 0.8  # stance
    quarter = env.gait.samples // 4
    env.gait = dataclasses.replace(env.gait, angles=np.roll(env.gait.angles, -quarter, axis=0))
    rolled = gait.reference_foot_phases(env)
    shift = quarter / env.gait.samples
    for event in ("heel_strike_phase", "lift_off_phase"):
        moved = (base[event] - rolled[event]) % 1.0
        assert moved == pytest.approx(shift, abs=0.03)
