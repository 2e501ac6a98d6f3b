import gymnasium as gym
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from fallsafe.errors import FallsafeError
from fallsafe.learn.ppo import PPOSettings, new_ppo
from fallsafe.learn.ppo_run import start_from


def _model(net, seed):
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
    return new_ppo(env, PPOSettings(n_steps=16, minibatch=8, net=net), seed=seed)


def test_a_run_starts_from_another_runs_weights(tmp_path):
    trained = _model([8, 8], seed=1)
    (tmp_path / "run").mkdir()
    trained.save(tmp_path / "run" / "policy.zip")
    fresh = _model([8, 8], seed=2)
    before = [p.clone() for p in fresh.policy.parameters()]
    start_from(fresh, tmp_path / "run")
    after = list(fresh.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    for mine, theirs in zip(after, trained.policy.parameters(), strict=True):
        assert torch.equal(mine, theirs)


def test_weights_of_another_shape_or_no_policy_are_refused(tmp_path):
    (tmp_path / "run").mkdir()
    _model([8, 8], seed=1).save(tmp_path / "run" / "policy.zip")
    with pytest.raises(FallsafeError, match="do not fit this run's policy"):
        start_from(_model([16], seed=2), tmp_path / "run")
    with pytest.raises(FallsafeError, match="no policy.zip or checkpoint/model.zip"):
        start_from(_model([8, 8], seed=2), tmp_path)
