"""Loading a trained Stable-Baselines3 policy as a controller with `act(observation)`."""

from __future__ import annotations

import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from fallsafe.errors import FallsafeError
from fallsafe.learn.numpy_net import numpy_forward

ALGORITHMS = ("PPO", "TRPO", "SAC", "TD3", "A2C")


class PolicyController:
    """A deterministic SB3 policy.

    For an actor-critic MLP on vector observations with Gaussian actions (PPO, A2C, TRPO
    as fallsafe trains them) and tanh or ReLU layers, `act` runs the actor's layers in
    NumPy on a copy of their float32 weights: the action mean that `predict` returns, to
    float32 rounding (the two libraries sum the products in different orders), without
    the per-call bookkeeping and PyTorch dispatch that take most of a `predict` call for
    one observation. The copy is taken when the controller is made.
    Other policies go through `predict`."""

    def __init__(self, model):
        self.model = model
        self._actor = _gaussian_mlp_actor(model.policy)
        if self._actor is not None:
            space = model.policy.action_space
            self._low, self._high, self._shape = space.low, space.high, space.shape

    def act(self, observation: np.ndarray) -> np.ndarray:
        if self._actor is None:
            action, _ = self.model.predict(observation, deterministic=True)
            return action
        mean = self._actor(np.asarray(observation, dtype=np.float32).reshape(-1))
        return np.clip(mean.reshape(self._shape), self._low, self._high)


def _gaussian_mlp_actor(policy) -> Callable[[np.ndarray], np.ndarray] | None:
    """The actor's layers (MLP, action mean) as a NumPy function of one float32
    observation, when `predict` would return their output clipped to the action bounds;
    None for any other policy."""
    from gymnasium import spaces
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not (
        type(policy) is ActorCriticPolicy
        and isinstance(policy.action_dist, DiagGaussianDistribution)
        and isinstance(policy.observation_space, spaces.Box)
        and len(policy.observation_space.shape) == 1
        and isinstance(policy.action_space, spaces.Box)
        and not policy.squash_output
        and type(policy.pi_features_extractor) is FlattenExtractor
    ):
        return None
    return numpy_forward([*policy.mlp_extractor.policy_net, policy.action_net])


def load_policy(path: str | Path) -> PolicyController:
    """Load `path`: an SB3 .zip, or a fallsafe policy folder (manifest.json + policy.zip)."""
    path = Path(path)
    algorithm = None
    if path.is_dir():
        # Only the algorithm is read here: a folder may hold just policy.zip and it.
        manifest = path / "manifest.json"
        try:
            data = json.loads(manifest.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise FallsafeError(
                f"policy folder '{path}': unreadable manifest.json ({err})"
            ) from None
        algorithm = data.get("algorithm") if isinstance(data, dict) else None
        if algorithm is not None and algorithm not in ALGORITHMS:
            raise FallsafeError(
                f"policy folder '{path}': algorithm {algorithm!r}; expected one of "
                f"{', '.join(ALGORITHMS)}"
            )
        path = path / "policy.zip"
    if not path.is_file():
        raise FallsafeError(f"policy file '{path}' does not exist")
    if not zipfile.is_zipfile(path):
        raise FallsafeError(f"'{path}' is not a policy: expected a Stable-Baselines3 .zip file")
    with zipfile.ZipFile(path) as z:
        if "data" not in z.namelist():
            raise FallsafeError(f"'{path}' is a zip but not a Stable-Baselines3 policy (no 'data')")
    import sb3_contrib
    import stable_baselines3
    import torch

    names = [algorithm] if algorithm else list(ALGORITHMS)
    last = ""
    # Loading builds the networks with orthogonal initialisation (QR decompositions) before
    # reading the weights; on a busy machine PyTorch's worker threads turn each into
    # hundreds of milliseconds where one thread takes one.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for name in names:
            cls = getattr(stable_baselines3, name, None) or getattr(sb3_contrib, name, None)
            if cls is None:
                continue
            try:
                return PolicyController(cls.load(path, device="cpu"))
            except Exception as err:  # a wrong class or a corrupt file; try the next
                last = str(err).splitlines()[0] if str(err) else type(err).__name__
    finally:
        torch.set_num_threads(threads)
    raise FallsafeError(f"'{path}' does not load as a policy ({', '.join(names)}): {last}")
