import gymnasium as gym
import numpy as np
import pytest

import fallsafe.tasks  # noqa: F401 - registers the ids
from fallsafe.errors import FallsafeError
from fallsafe.methods.transfer.envs import (
    EnvironmentSet,
    ErrorAwareVecEnv,
    ZeroErrorVecEnv,
    make_vec_env,
    observed_names,
)
from fallsafe.methods.transfer.error import ErrorFunction
from fallsafe.tasks import CARTPOLE

STATE_DIM = 4  # the pendulum's state; mu (3) follows it


def _space():
    return gym.make(CARTPOLE).unwrapped.parameter_space()


def test_environment_sets_are_seeded_and_split():
    a = EnvironmentSet.draw(_space(), 5, 3, seed=1)
    b = EnvironmentSet.draw(_space(), 5, 3, seed=1)
    assert a.train == b.train and a.validation == b.validation
    assert len(a.train) == 5 and len(a.validation) == 3 and a.train[0] != a.validation[0]
    assert a.reference == _space().defaults()
    test = a.testing(4)
    assert all(0.0 <= t["hinge_damping"] <= 0.3 for t in test)  # from the testing ranges


def test_a_draw_the_task_refuses_is_drawn_again_and_named():
    plain = EnvironmentSet.draw(_space(), 4, 2, seed=3)
    refuse_first = iter([False, True, True, True, True, True, True])
    d = EnvironmentSet.draw(_space(), 4, 2, seed=3, admits=lambda values: next(refuse_first))
    assert d.rejected == [plain.train[0]]  # the refused draw is kept, the rest move up
    assert d.train == plain.train[1:] + [plain.validation[0]]
    assert d.validation[0] == plain.validation[1] and len(d.validation) == 2
    assert EnvironmentSet.draw(_space(), 4, 2, 3, admits=lambda v: True).train == plain.train
    with pytest.raises(FallsafeError, match="cannot take part"):
        EnvironmentSet.draw(_space(), 4, 2, seed=3, admits=lambda values: False)


class _Recorder:
    """A policy whose mean action is a known function of the observation."""

    def __init__(self):
        self.seen = []

    def __call__(self, obs):
        self.seen.append(obs.copy())
        return np.tanh(obs[:, :1] + obs[:, -1:])  # depends on e: 0 must be passed in


def test_error_aware_observation_is_s_mu_and_E_of_the_zero_error_action():
    mu = observed_names("eap", _space())
    venv = make_vec_env(CARTPOLE, mu, EnvironmentSet.draw(_space(), 3, 1, 0).train, 2, 0)
    fn = ErrorFunction(STATE_DIM, 1, 3, representation="projected", size=2, hidden=(8,))
    policy = _Recorder()
    aware = ErrorAwareVecEnv(venv, fn, policy, STATE_DIM)
    plain = ZeroErrorVecEnv(make_vec_env(CARTPOLE, mu, [_space().defaults()], 2, 0), 2)
    assert aware.observation_space.shape == (STATE_DIM + 3 + 2,)
    assert plain.observation_space.shape == aware.observation_space.shape
    obs = aware.reset()
    queried = policy.seen[-1]
    np.testing.assert_array_equal(queried[:, -2:], 0.0)  # pi(s, mu, e = 0)
    s, mu = obs[:, :STATE_DIM], obs[:, STATE_DIM:-2]
    np.testing.assert_allclose(queried[:, :-2], obs[:, :-2])
    expected = fn.error(s, policy(queried.astype(np.float32)), mu)
    np.testing.assert_allclose(obs[:, -2:], expected, rtol=1e-5)
    obs, *_ = aware.step(np.zeros((2, 1)))
    assert obs.shape == (2, STATE_DIM + 5) and np.all(plain.reset()[:, -2:] == 0)


def test_each_method_observes_what_it_may():
    space, choices = _space(), [_space().defaults()]
    names = {m: observed_names(m, space) for m in ("dr", "eap", "up")}
    assert names["dr"] == [] and names["eap"] == space.subset(True)
    assert set(names["up"]) == set(space.names)
    shapes = {m: make_vec_env(CARTPOLE, n, choices, 1, 0).observation_space.shape
              for m, n in names.items()}  # fmt: skip
    assert shapes == {"dr": (4,), "eap": (7,), "up": (10,)}
    # the split ablation: any parameters may be the observed ones
    split = observed_names("eap", space, ["hinge_damping", "cart_mass"])
    assert split == ["hinge_damping", "cart_mass"]
    assert make_vec_env(CARTPOLE, split, choices, 1, 0).observation_space.shape == (6,)


def test_reference_environment_can_be_a_seeded_draw():
    nominal = EnvironmentSet.draw(_space(), 3, 1, 0)
    other = EnvironmentSet.draw(_space(), 3, 1, 0, reference=2)
    assert other.reference != nominal.reference and other.train == nominal.train
    assert other.reference == EnvironmentSet.draw(_space(), 3, 1, 5, reference=2).reference


def test_the_centre_reference_is_the_middle_of_every_training_range():
    space = _space()
    centre = EnvironmentSet.draw(space, 3, 1, 0, reference="centre")
    assert centre.train == EnvironmentSet.draw(space, 3, 1, 0).train
    for name, r in space.train.items():
        assert centre.reference[name] == pytest.approx((r.low + r.high) / 2)
    with pytest.raises(FallsafeError, match="reference centre: the middle of the training"):
        EnvironmentSet.draw(
            space, 3, 1, 0, reference="centre", admits=lambda v: v != centre.reference
        )


def test_the_people_s_centre_reference_lies_inside_training_where_the_nominal_does_not():
    from fallsafe.tasks.assistive_transfer import AssistiveTransfer

    space = AssistiveTransfer.parameter_space()
    nominal = EnvironmentSet.draw(space, 3, 1, 0).reference
    centre = EnvironmentSet.draw(space, 3, 1, 0, reference="centre").reference
    assert np.abs(space.normalise(nominal)).max() > 1  # chapter 4's person: feet beyond
    assert np.abs(space.normalise(centre)).max() == pytest.approx(0.0)


def test_a_reference_the_task_refuses_is_drawn_again():
    space = _space()
    refused = EnvironmentSet.draw(space, 3, 1, 0, reference=1).reference
    admitted = EnvironmentSet.draw(space, 3, 1, 0, reference=1, admits=lambda v: v != refused)
    assert admitted.reference != refused
    assert all(r.low <= admitted.reference[n] <= r.high for n, r in space.train.items())
