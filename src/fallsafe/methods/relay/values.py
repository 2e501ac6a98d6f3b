"""A PPO policy's value function as a function of relay states, batched and differentiable."""

from __future__ import annotations

import numpy as np
import torch


def value_of_observations(model, observations: torch.Tensor) -> torch.Tensor:
    """V(o) of an SB3 actor-critic for a batch of observations, shape (n,), with gradients."""
    policy = model.policy
    features = policy.extract_features(observations.float(), policy.vf_features_extractor)
    return policy.value_net(policy.mlp_extractor.forward_critic(features)).squeeze(-1)


def values(model, task, states: np.ndarray) -> np.ndarray:
    """V of relay states (n, d) through the task's observation map, no gradients."""
    with torch.no_grad():
        obs = task.observe_states(torch.as_tensor(np.atleast_2d(states), dtype=torch.float32))
        return value_of_observations(model, obs).numpy()


def refit_value(model, task, states: np.ndarray, targets: np.ndarray, epochs: int = 300) -> None:
    """Regress the critic on Monte Carlo discounted returns from the threshold states."""
    policy = model.policy
    params = list(policy.mlp_extractor.value_net.parameters()) + list(policy.value_net.parameters())
    optimiser = torch.optim.Adam(params, lr=1e-3)
    obs = task.observe_states(torch.as_tensor(states, dtype=torch.float32))
    y = torch.as_tensor(targets, dtype=torch.float32)
    for _ in range(epochs):
        optimiser.zero_grad()
        loss = torch.mean((value_of_observations(model, obs) - y) ** 2)
        loss.backward()
        optimiser.step()
