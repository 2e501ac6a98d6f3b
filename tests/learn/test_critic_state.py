import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from fallsafe.errors import FallsafeError
from fallsafe.learn.critic_state import (
    CriticStateInInfo,
    CriticStateVecEnv,
    PrivilegedCriticPolicy,
    critic_state_size,
)
from fallsafe.learn.ppo import PPOSettings, new_ppo


class Counter(gym.Env):
    """Observes noise; its critic state is the step count, 3 steps an episode."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (2,))
    action_space = gym.spaces.Box(-1.0, 1.0, (1,))
    critic_observation_space = gym.spaces.Box(-np.inf, np.inf, (1,))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self.np_random.uniform(-1, 1, 2).astype(np.float32), {}

    def step(self, action):
        self.t += 1
        obs = self.np_random.uniform(-1, 1, 2).astype(np.float32)
        return obs, float(action[0]), False, self.t == 3, {}

    def critic_state(self):
        return np.array([10.0 * self.t])


def _venv():
    return CriticStateVecEnv(DummyVecEnv([lambda: CriticStateInInfo(Counter())]), 1)


def test_the_critic_state_follows_each_observation_and_its_episodes_end():
    venv = _venv()
    assert venv.observation_space.shape == (3,)
    assert venv.reset()[0, -1] == 0.0
    seen = []
    for _ in range(4):
        obs, _, dones, infos = venv.step(np.zeros((1, 1)))
        seen.append(obs[0, -1])
        if dones[0]:  # the ended episode's last state; the observation: the new episode's
            assert infos[0]["terminal_observation"][-1] == 30.0
    assert seen == [10.0, 20.0, 0.0, 10.0]


def test_a_task_without_a_critic_state_is_refused_by_name():
    with pytest.raises(FallsafeError, match="CartPole-v1 offers no critic state"):
        critic_state_size(gym.make("CartPole-v1"))
    assert critic_state_size(Counter()) == 1


def test_the_actor_reads_only_its_inputs_and_the_critic_reads_all(tmp_path):
    venv = _venv()
    model = new_ppo(venv, PPOSettings(n_steps=8, minibatch=8, net=[8]), seed=0, actor_inputs=2)
    policy = model.policy
    obs = torch.tensor([[0.3, -0.2, 0.0], [0.3, -0.2, 5.0]])
    with torch.no_grad():
        actions = policy.get_distribution(obs).distribution.mean
        values = policy.predict_values(obs)
    assert torch.equal(actions[0], actions[1]) and not torch.equal(values[0], values[1])
    first = policy.mlp_extractor.policy_net[0].weight
    start = first.detach().clone()
    model.learn(16)
    # the actor's weights on the critic's entry get no gradient; the others learn
    assert torch.equal(first[:, 2], start[:, 2]) and not torch.equal(first[:, :2], start[:, :2])
    with torch.no_grad():
        actions = policy.get_distribution(obs).distribution.mean
    model.save(tmp_path / "m.zip")
    loaded = PPO.load(tmp_path / "m.zip", device="cpu")
    assert isinstance(loaded.policy, PrivilegedCriticPolicy) and loaded.policy.actor_inputs == 2
    with torch.no_grad():
        again = loaded.policy.get_distribution(obs).distribution.mean
    torch.testing.assert_close(again, actions)


def test_actor_inputs_beyond_the_observation_are_refused():
    with pytest.raises(FallsafeError, match="actor_inputs 4"):
        new_ppo(_venv(), PPOSettings(n_steps=8, minibatch=8), seed=0, actor_inputs=4)
