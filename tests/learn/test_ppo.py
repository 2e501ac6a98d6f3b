import math

import gymnasium as gym
import numpy as np
import pytest
from pydantic import ValidationError
from stable_baselines3.common.vec_env import DummyVecEnv

from fallsafe.learn.ppo import PPOSettings, new_ppo
from fallsafe.methods.assist.config import RecoveryConfig, WalkingConfig
from fallsafe.methods.balance.config import BalanceConfig
from fallsafe.methods.transfer.config import TransferConfig


def test_settings_come_from_the_config_and_sb3_defaults_fill_the_rest():
    walking = PPOSettings.of(WalkingConfig())
    assert (walking.n_steps, walking.minibatch, walking.epochs) == (512, 2048, 5)
    assert (walking.gamma, walking.init_log_std, walking.net) == (0.98, -1.6, [128, 128])
    # the transfer config exposes no epochs, gamma or GAE lambda: SB3's defaults
    transfer = PPOSettings.of(TransferConfig(task="cartpole"))
    assert (transfer.epochs, transfer.gamma, transfer.gae_lambda) == (10, 0.99, 0.95)
    assert transfer.net == TransferConfig(task="cartpole").net
    balance = PPOSettings.of(BalanceConfig(), n_steps=7, init_log_std=math.log(0.3))
    assert balance.n_steps == 7 and balance.net == [32, 32]


def test_one_setting_has_one_set_of_bounds_in_every_config():
    for config in (WalkingConfig, RecoveryConfig, BalanceConfig):
        with pytest.raises(ValidationError, match="net"):
            config(net=[64, 0])
        with pytest.raises(ValidationError, match="minibatch"):
            config(minibatch=4)


def test_the_model_has_the_settings():
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1")] * 2)
    settings = PPOSettings(n_steps=16, minibatch=8, epochs=3, gamma=0.9, init_log_std=-1.0,
                           net=[8, 4])  # fmt: skip
    model = new_ppo(env, settings, seed=3)
    assert (model.n_steps, model.batch_size, model.n_epochs, model.gamma) == (16, 8, 3, 0.9)
    assert model.policy.log_std.detach().numpy() == pytest.approx([-1.0])
    widths = [layer.out_features for layer in model.policy.mlp_extractor.policy_net
              if hasattr(layer, "out_features")]  # fmt: skip
    assert widths == [8, 4]
    assert model.seed == 3


def test_gsde_exploration_holds_its_noise_between_resamples():
    env = DummyVecEnv([lambda: gym.make("Pendulum-v1")])
    model = new_ppo(env, PPOSettings(n_steps=16, minibatch=8, use_sde=True, net=[8]), seed=0)
    assert model.use_sde and model.policy.use_sde
    obs = env.reset()
    first = model.policy.predict(obs, deterministic=False)[0]
    again = model.policy.predict(obs, deterministic=False)[0]
    np.testing.assert_array_equal(first, again)  # the same state, the same noise
    model.policy.reset_noise()
    assert not np.array_equal(model.policy.predict(obs, deterministic=False)[0], first)
