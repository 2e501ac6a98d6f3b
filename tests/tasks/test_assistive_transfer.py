import numpy as np
import pytest

from fallsafe.bodies import exo, human
from fallsafe.errors import FallsafeError
from fallsafe.methods.transfer.envs import EnvironmentSet
from fallsafe.sim.sensors import imu_reading, roll_pitch_yaw
from fallsafe.tasks.assistive_transfer import AssistiveTransfer

MU = ["mass", "height", "leg_length", "foot_length"]


@pytest.fixture(scope="module")
def env():
    return AssistiveTransfer(observed=MU, sensor_delay=0.0)


def test_the_device_state_is_17_numbers_then_the_observed_parameters(env):
    person = {"mass": 60.0, "height": 1.6, "leg_length": 0.78, "foot_length": 0.22}
    obs, _ = env.reset(seed=0, options={"params": person})
    assert obs.shape == (17 + 4,) == env.observation_space.shape
    assert env.action_space.shape == (4,)  # flexion and adduction at both hips
    assert env.device_on  # the walk before the push is skipped: the device acts now
    # orientation: the IMU's roll, pitch and yaw, read now (no device delay here)
    quat = imu_reading(env.model, env.data, exo.IMU_SITE)["orientation"]
    assert obs[3:6] == pytest.approx(roll_pitch_yaw(quat), abs=1e-6)
    np.testing.assert_allclose(obs[17:], env.space.normalise(env.space.complete(person), MU))
    # a testing person heavier than anyone in training is told the heaviest training mass
    heavy = {**person, "mass": 90.0}
    obs, _ = env.reset(seed=0, options={"params": heavy})
    assert obs[17] == 1.0 and env.space.normalise(heavy, ["mass"])[0] > 1.5


def test_training_and_testing_people_lie_in_their_ranges():
    space = AssistiveTransfer.parameter_space()
    people = EnvironmentSet.draw(space, n_train=10, n_validation=5, seed=0)
    testing = people.testing(5)
    for group, ranges in ((people.train + people.validation, human.TRAIN_RANGES),
                          (testing, human.TEST_RANGES)):  # fmt: skip
        for person in group:
            for name, value in person.items():
                assert ranges[name][0] <= value <= ranges[name][1], name
            low, high = human.LEG_TO_HEIGHT
            assert low * person["height"] - 1e-9 <= person["leg_length"]
            assert person["leg_length"] <= high * person["height"] + 1e-9
    # where the thesis separates the ranges (foot length), no person is on the other side
    assert max(p["foot_length"] for p in people.train) <= min(p["foot_length"] for p in testing)
    assert space.subset(True) == MU


def test_a_restored_state_starts_with_the_device_on_and_the_same_kinematic_readings(env):
    env.reset(seed=1, options={"params": {}})
    for _ in range(5):
        obs, *_ = env.step(np.zeros(4))
    qpos, qvel, time = env.data.qpos.copy(), env.data.qvel.copy(), float(env.data.time)
    other = AssistiveTransfer(observed=MU, sensor_delay=0.0)
    other.reset(seed=2, options={"params": {}})
    before = other.observe()
    restored = other.restore_state(qpos, qvel, time)
    # The hip encoders read the state itself; the IMU reads MuJoCo's sensors, which a
    # running simulation computed one physics step (2 ms) before its state (and the
    # linear acceleration depends on the controls too).
    np.testing.assert_allclose(restored[9:17], obs[9:17], atol=1e-9)
    np.testing.assert_allclose(restored[0:6], obs[0:6], atol=0.02)
    assert np.abs(before[9:17] - obs[9:17]).max() > 0.05  # another person's state before
    assert other.device_on and other.pushes == []
    other.step(np.zeros(4))
    assert other.device_on and other.data.time == pytest.approx(time + other.dt)


def test_an_unknown_observed_parameter_is_named():
    with pytest.raises(FallsafeError, match="unknown parameter 'bogus'"):
        AssistiveTransfer(observed=["bogus"])


# A short, heavy person of the training ranges (seed 0's D, validation person 2).
SHORT_AND_HEAVY = {
    "mass": 67.5, "height": 1.436, "leg_length": 0.703, "foot_length": 0.226,
    "joint_damping": 0.564, "torque_limit": 153.2, "pd_kp": 574.0, "pd_kd": 42.7,
    "sensor_delay": 0.054,
}  # fmt: skip


def test_the_default_walker_walks_a_person_the_chapter_4_walker_cannot():
    from fallsafe.policies import shipped

    people_walker = AssistiveTransfer.walks_unpushed(SHORT_AND_HEAVY, seconds=6.0)
    chapter_4_walker = AssistiveTransfer.walks_unpushed(
        SHORT_AND_HEAVY, seconds=6.0, human_policy=shipped("walking/human")
    )
    assert people_walker == 6.0
    assert chapter_4_walker < 3.0


# A tall, light person of the training ranges whom the walking policy cannot walk (seed 1's
# D, drawn sixth).
TALL_AND_LIGHT = {
    "mass": 47.2, "height": 1.799, "leg_length": 0.855, "foot_length": 0.215,
    "joint_damping": 0.348, "torque_limit": 124.8, "pd_kp": 514.7, "pd_kd": 47.5,
    "sensor_delay": 0.0333,
}  # fmt: skip


def test_the_study_admits_a_person_who_walks_20_s_and_refuses_one_who_falls():
    assert AssistiveTransfer.admits(SHORT_AND_HEAVY)
    assert AssistiveTransfer.walks_unpushed(TALL_AND_LIGHT) < 20.0
    assert not AssistiveTransfer.admits(TALL_AND_LIGHT)
