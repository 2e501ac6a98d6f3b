import gymnasium as gym
import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.sim import FallCriterion, parse_fall_criterion


def test_short_forms():
    assert parse_fall_criterion("tilt:45", default_body="torso") == FallCriterion(
        "tilt", "torso", np.radians(45)
    )
    assert parse_fall_criterion("height:pelvis:0.6") == FallCriterion("height", "pelvis", 0.6)
    assert parse_fall_criterion("contact:head") == FallCriterion("contact", "head")
    assert str(parse_fall_criterion("tilt:torso:30")) == "tilt:torso:30"


@pytest.mark.parametrize("text", ["tilt", "tilt:abc", "height:pelvis", "sink:1", "tilt:200"])
def test_bad_criteria(text):
    with pytest.raises(FallsafeError, match="fall criterion"):
        parse_fall_criterion(text, default_body="torso")


@pytest.mark.parametrize("fall", ["height:pelvis:0.35", "tilt:torso:40", "contact:nonfoot"])
def test_each_criterion_detects_an_unactuated_fall_and_its_time(fall):
    env = gym.make("fallsafe/ComanStand-v0", actuation="torque", fall=fall).unwrapped
    obs, _ = env.reset(seed=0)
    assert not env.fall.fallen(env.model, env.data)
    for _ in range(300):
        obs, _, fallen, _, info = env.step(np.zeros(23))
        if fallen:
            break
    assert fallen
    assert 0.1 < info["fall_time"] < 3.0


def test_unknown_body_in_criterion():
    with pytest.raises(FallsafeError, match="'tail' is not in the model"):
        gym.make("fallsafe/ComanStand-v0", fall="contact:tail")


@pytest.mark.parametrize("fall", ["tilt:com:45", "contact:com"])
def test_com_only_with_height(fall):
    with pytest.raises(FallsafeError, match="'com' only goes with height"):
        gym.make("fallsafe/ComanStand-v0", fall=fall)
