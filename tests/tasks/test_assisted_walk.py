import mujoco
import numpy as np
import pytest

from fallsafe.control import ZeroController
from fallsafe.errors import FallsafeError
from fallsafe.evaluate.gait import spatiotemporal, walk
from fallsafe.sim.push import Push
from fallsafe.tasks.assisted_walk import AssistedWalk, load_human, sensor_layout
from fallsafe.tasks.human_walk import WEIGHTS, HumanWalk


@pytest.fixture(scope="module")
def human():
    return load_human(None)


def _env(human, **kwargs) -> AssistedWalk:
    controller, options = human
    kwargs.setdefault("init_noise", 0.0)
    return AssistedWalk(human=controller, human_options=options, push_max=0.0, **kwargs)


@pytest.mark.parametrize(
    ("sensors", "actuation", "size"),
    [("imu", "2d", 6), ("encoders", "2d", 4), ("both", "2d", 10), ("both", "3d", 14)],
)
def test_the_observation_is_the_designs_sensors(human, sensors, actuation, size):
    env = _env(human, sensors=sensors, actuation=actuation)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (size,)
    assert env.action_space.shape == ((2,) if actuation == "2d" else (4,))
    assert sensor_layout(sensors, actuation)[list(sensor_layout(sensors, actuation))[-1]].stop


def test_a_design_without_encoders_cannot_see_the_hips(human):
    """Bending the hips (human and cuff together) changes what the encoders read and
    nothing of what an IMU-only device observes."""
    seen = {}
    for sensors in ("imu", "encoders"):
        env = _env(human, sensors=sensors, sensor_delay=0.0)
        env.reset(seed=0)
        before = env.observe()
        m, d = env.model, env.data
        for joint in ("left_hip_flexion", "exo_left_hip_flexion"):
            d.qpos[m.joint(joint).qposadr[0]] += 0.2
        mujoco.mj_forward(m, d)
        seen[sensors] = np.abs(env.observe() - before).max()
    assert seen["imu"] == 0.0
    assert seen["encoders"] > 0.1


def test_device_torque_saturates_at_the_designs_limit(human):
    env = _env(human, torque_limit=12.0, switch="always")
    env.reset(seed=0)
    env.step(np.array([5.0, -5.0]))
    assert np.allclose(env.data.ctrl[env.motors], [12.0, -12.0])
    assert np.all(np.abs(env.data.actuator_force[env.motors]) <= 12.0 + 1e-9)


def test_switch_off_applies_no_torque_and_push_switches_on_at_onset(human):
    # A predictor named beside another switch is not used (a recovery policy's arguments
    # with the switch set to off: the device worn and idle).
    env = _env(human, switch="off", predictor="no/such/predictor")
    assert env.predictor is None
    env.reset(seed=0)
    env.step(np.ones(2))
    assert not env.device_on and np.all(env.data.ctrl[env.motors] == 0.0)

    env = _env(human, switch="push")
    push = Push("pelvis", 0.0, 100.0, 0.05, 0.5)
    env.reset(seed=0, options={"pushes": [push]})
    on = []
    for _ in range(40):
        _, _, _, _, info = env.step(np.ones(2))
        on.append((info["time"], info["device_on"]))
    assert all(state == (t >= 0.5 - 1e-9) for t, state in on)


def test_skip_idle_starts_the_agent_where_the_device_acts_and_keeps_the_walk(human):
    """With skip_idle the agent's first observation is at the push, and the walk is the
    same as the one stepped by hand with the device idle until then."""
    push = Push("pelvis", 0.0, 100.0, 0.05, 0.5)
    skipping = _env(human, switch="push", skip_idle=True)
    obs, info = skipping.reset(seed=0, options={"pushes": [push]})
    assert skipping.device_on and info["time"] == pytest.approx(0.5)

    stepped = _env(human, switch="push")
    stepped.reset(seed=0, options={"pushes": [push]})
    while not stepped.device_on:
        by_hand, *_ = stepped.step(np.zeros(2))
    np.testing.assert_allclose(obs, by_hand)
    np.testing.assert_allclose(skipping.data.qpos, stepped.data.qpos)
    with pytest.raises(FallsafeError, match="never acts"):
        _env(human, switch="off", skip_idle=True)


class _FiresBetween:
    """A stand-in predictor that predicts a fall between two times of its env."""

    def __init__(self, start: float, end: float):
        self.start, self.end, self.env = start, end, None

    def reset(self) -> None:
        self.resets = getattr(self, "resets", 0) + 1

    def update(self, reading: np.ndarray) -> bool:
        return self.start <= self.env.data.time < self.end


def test_predictor_switches_the_device_on_and_off_after_steady_seconds(human):
    predictor = _FiresBetween(0.4, 0.6)
    controller, options = human
    env = AssistedWalk(
        human=controller,
        human_options=options,
        push_max=0.0,
        switch="predictor",
        predictor=predictor,
        steady_seconds=0.5,
    )
    predictor.env = env
    env.reset(seed=0)
    states = []
    for _ in range(80):
        _, _, _, _, info = env.step(np.zeros(2))
        states.append((round(info["time"], 3), info["device_on"]))
    on = [t for t, s in states if s]
    # On from the first firing at 0.4 s until 0.5 s after the last (0.58 s).
    assert on[0] == pytest.approx(0.4) and on[-1] == pytest.approx(1.06)
    assert env.switched == [(pytest.approx(0.4), True), (pytest.approx(1.08), False)]
    # The default design falls back on the shipped predictor; another design has none.
    default = AssistedWalk(human=controller, human_options=options, switch="predictor")
    assert default.predictor.history == 3
    with pytest.raises(FallsafeError, match="predictor"):
        AssistedWalk(human=controller, human_options=options, switch="predictor", sensors="imu")


def test_wearing_the_idle_device_leaves_the_gait_within_five_percent(human):
    controller, options = human
    alone = walk(
        HumanWalk(push_max=0.0, random_phase=False, init_noise=0.0, **options), controller, 8.0
    )
    worn = walk(_env(human, switch="off"), ZeroController(2), 8.0)
    assert worn.fall_time is None and alone.fall_time is None
    a, w = spatiotemporal(alone), spatiotemporal(worn)
    for key in ("speed_mps", "cadence_steps_per_min"):
        assert w[key] == pytest.approx(a[key], rel=0.05), key


def test_bad_designs_are_refused(human):
    with pytest.raises(FallsafeError, match="sensors"):
        _env(human, sensors="gps")
    with pytest.raises(FallsafeError, match="switch"):
        _env(human, switch="sometimes")
    with pytest.raises(FallsafeError, match="torque_limit"):
        _env(human, torque_limit=float("nan"))


def test_the_reward_is_never_negative_so_falling_never_pays(human):
    env = _env(human, switch="off")
    env.reset(seed=0, options={"pushes": [Push("pelvis", 1.57, 3000.0, 0.05, 0.3)]})
    rewards = []
    for _ in range(100):
        _, reward, fallen, _, _ = env.step(np.zeros(2))
        rewards.append(reward)
        if fallen:
            break
    assert fallen and min(rewards) == 0.0 and max(rewards) > 3.0


def test_action_repeat_holds_the_devices_torques_and_sums_the_held_steps_rewards(human):
    held = _env(human, switch="always", action_repeat=5)
    single = _env(human, switch="always")
    held.reset(seed=3)
    single.reset(seed=3)
    action = np.array([0.7, -0.4])
    for _ in range(4):
        _, reward, *_ = held.step(action)
        expected = sum(single.step(action)[1] for _ in range(5))
        assert reward == pytest.approx(expected, rel=1e-12)
        assert held.data.time == pytest.approx(single.data.time)
        np.testing.assert_array_equal(held.data.qpos, single.data.qpos)
    with pytest.raises(FallsafeError, match="action_repeat"):
        _env(human, action_repeat=0)


def test_the_switch_clock_counts_from_the_push_that_switched_the_device_on(human):
    env = _env(human, switch="push", switch_clock=True)
    assert env.observation_space.shape == (11,)  # both-2d's 10 readings and the clock
    obs, _ = env.reset(seed=0, options={"pushes": [Push("pelvis", 0.0, 100.0, 0.05, 0.5)]})
    assert obs[-1] == 0.0
    clock = []
    for _ in range(60):
        obs, *_ = env.step(np.zeros(2))
        clock.append(obs[-1])
    on = env.switched[0][0]
    assert on == pytest.approx(0.5, abs=env.dt)
    assert clock[-1] == pytest.approx(min(1.0, (env.data.time - on) / 2.0))
    assert clock[0] == 0.0 and np.all(np.diff(clock) >= 0) and clock[-1] > 0.2


def test_a_plan_is_chosen_at_the_switch_and_played_piece_by_piece(human):
    """With plans the device's action at its switch-on is the whole plan, played in that
    step exactly as the same torques held step by step; steps before it are idle whatever
    the action, and after it the device stays idle until it switches on again."""
    push = {"pushes": [Push("pelvis", 0.0, 100.0, 0.05, 0.5)]}
    planned = _env(human, switch="push", plan_pieces=3, action_repeat=2, episode_seconds=4.0)
    stepped = _env(human, switch="push", episode_seconds=4.0)
    assert planned.action_space.shape == (6,)
    planned.reset(seed=1, options=push)
    stepped.reset(seed=1, options=push)
    plan = np.array([[0.9, -0.5], [-0.3, 0.8], [0.4, 0.4]])
    while not planned.device_on:  # before the push: no plan is due, the action is ignored
        planned.step(np.ones(6))
        stepped.step(np.zeros(2))
    np.testing.assert_array_equal(planned.data.qpos, stepped.data.qpos)
    steps_left = (4.0 - planned.data.time) / planned.dt
    _, reward, *_ = planned.step(plan.ravel())
    expected = sum(stepped.step(piece)[1] for piece in np.repeat(plan, 2, axis=0))
    assert planned.data.time == pytest.approx(stepped.data.time)
    np.testing.assert_array_equal(planned.data.qpos, stepped.data.qpos)
    assert reward == pytest.approx(expected / steps_left, rel=1e-12)
    planned.step(np.ones(6))  # the plan is spent: idle
    stepped.step(np.zeros(2))
    np.testing.assert_array_equal(planned.last_torque, np.zeros(2))
    np.testing.assert_array_equal(planned.data.qpos, stepped.data.qpos)
    with pytest.raises(FallsafeError, match="plan_pieces"):
        _env(human, plan_pieces=-1)
    planned.reset(seed=1, options=push)  # a new episode: a plan is due at the next switch-on
    while not planned.device_on:
        planned.step(np.zeros(6))
    assert planned.plan_due
    with pytest.raises(FallsafeError, match="plan_pieces x hips"):
        planned.step(np.zeros(2))


class _Firing:
    """A stand-in fall predictor that fires on the readings numbered in `calls`."""

    def __init__(self, calls: set[int]):
        self.calls, self.count = calls, 0

    def reset(self) -> None:
        self.count = 0

    def update(self, reading: np.ndarray) -> bool:
        self.count += 1
        return self.count in self.calls


def test_a_plan_stops_where_the_device_switches_off_and_a_new_one_is_due_when_on_again(human):
    predictor = _Firing({10, 11, 40, 41})
    env = _env(human, switch="predictor", predictor=predictor, steady_seconds=0.1,
               plan_pieces=2, action_repeat=25)  # fmt: skip
    env.reset(seed=0)
    while not env.plan_due:
        env.step(np.zeros(4))
    start = env.data.time
    env.step(np.full(4, 0.5))  # a plan of 1 s: the device switches off 0.1 s on
    assert not env.device_on
    assert env.data.time - start == pytest.approx(0.1, abs=2.5 * env.dt)
    while not env.device_on:  # idle, one control step at a time
        before = env.data.time
        env.step(np.full(4, 0.5))
        assert env.data.time - before == pytest.approx(env.dt)
        np.testing.assert_array_equal(env.last_torque, np.zeros(2))
    assert env.plan_due


def test_with_skip_idle_a_planned_episode_is_one_decision(human):
    env = _env(human, switch="push", plan_pieces=2, action_repeat=5, skip_idle=True,
               episode_seconds=3.0)  # fmt: skip
    env.reset(seed=0, options={"pushes": [Push("pelvis", 0.0, 50.0, 0.05, 1.0)]})
    assert env.device_on and env.plan_due
    _, reward, fallen, truncated, _ = env.step(np.zeros(4))
    assert truncated and not fallen
    assert env.data.time == pytest.approx(3.0, abs=env.dt)
    # the walk's mean reward over the rest of the episode: at most one step's largest
    assert 0.0 < reward <= sum(w for k, w in WEIGHTS.items() if k != "torque")


def test_switch_delay_turns_the_device_on_that_long_after_the_push(human):
    env = _env(human, switch="push", switch_delay=0.1)
    env.reset(seed=0, options={"pushes": [Push("pelvis", 0.0, 100.0, 0.05, 0.5)]})
    while not env.device_on:
        env.step(np.zeros(2))
    assert env.switched[0][0] == pytest.approx(0.6, abs=env.dt)
    with pytest.raises(FallsafeError, match="switch_delay"):
        _env(human, switch="push", switch_delay=-0.1)


def test_the_critic_state_holds_the_walk_the_push_and_the_person_the_sensors_miss(human):
    env = _env(human, switch="push")
    size = env.human_observation_space.shape[0] + 3 + len(env.space.names)
    assert env.critic_observation_space.shape == (size,)
    push = Push("pelvis", np.pi / 2, 400.0, 0.05, 0.5)  # to the person's left
    env.reset(seed=0, options={"pushes": [push], "params": {"mass": 80.0}})
    walk = slice(0, env.human_observation_space.shape[0])
    before = env.critic_state()
    assert before.shape == (size,) and np.all(before[walk.stop : walk.stop + 3] == 0.0)
    np.testing.assert_allclose(before[walk], HumanWalk.observe(env), rtol=1e-6, atol=1e-7)
    person = env.space.normalise(env.space.complete(env.params))
    np.testing.assert_allclose(before[-len(env.space.names) :], person, rtol=1e-6)
    while env.data.time < 0.7:
        env.step(np.zeros(2))
    after = env.critic_state()[walk.stop : walk.stop + 3]
    # the force in the heading frame (the person walks along +x: it points left), over 1 kN
    assert after[0] == pytest.approx(0.0, abs=0.05) and after[1] == pytest.approx(0.4, abs=0.05)
    assert after[2] == pytest.approx((env.data.time - 0.5) / 2.0)
