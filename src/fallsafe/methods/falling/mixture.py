"""The mixture of actor-critics (Kumar, Ha & Liu 2017): one pair per candidate contact.

Critic k estimates the fall's score (the smallest reward 1 / (1 + j) still to come,
discounted) if contact k is made next; actor k gives the action (dr, theta2, r2) that
makes it. At each impact the policy evaluates every critic that the contact graph allows
and acts with the actor of the highest: the discrete contact plan is the choice of a
critic, the continuous control is the actor's output.

Networks (tanh): critics share their first hidden layer of 32 and each has a second of 32;
actors have three hidden layers of 128. Actor outputs pass a tanh times `actor_reach`
and are clipped to [-1, 1], then scaled to the contact's action box: with a reach above
1 an actor reaches the box's edge (where the best stoppers often lie: the longest, with
the leg shortened most) with its tanh unsaturated, so learning does not stall short of
it.

Learning (`update`):
- critic target  y = r                                   at the end of a fall,
                 y = min(r, gamma max_k V'_k(s'))          otherwise (V' the target critics),
  so the objective is the minimal reward along the fall, not a sum;
- CACLA actor update: move actor k toward the action taken only when the target y beats
  the critic: y > V_k(s) (the action did better than expected), or, given the contact
  graph, y > max_j V_j(s) over the contacts allowed at s (the thesis's condition: better
  than the best choice was expected to do).

`imitate` is a plain regression of the actors onto the actions of a batch (the planner's,
to start the actors where the planner acts).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from fallsafe.errors import FallsafeError
from fallsafe.files import load_torch
from fallsafe.learn.numpy_net import numpy_forward
from fallsafe.methods.falling.abstract import (
    N_CONTACTS,
    AbstractFallModel,
    FallState,
)

OBS_DIM = 3 + N_CONTACTS + 1


def observe(state: FallState, model: AbstractFallModel, impacts: bool = True) -> np.ndarray:
    """Network input: normalised (theta, theta_dot, r), the pivot contact, and the impacts
    made so far (0 without `impacts`: the thesis's observation has no such count)."""
    obs = np.zeros(OBS_DIM, dtype=np.float32)
    obs[0] = state.theta
    obs[1] = state.theta_dot / 5.0
    obs[2] = (state.r - 0.15) / 0.05
    obs[3 + state.contact] = 1.0
    if impacts:
        obs[-1] = state.impacts / model.max_contacts
    return obs


class MixtureOfActorCritics(nn.Module):
    """n actor-critic pairs over one input; see the module docstring."""

    def __init__(
        self,
        action_low: np.ndarray,
        action_high: np.ndarray,
        critic_hidden: int = 32,
        actor_hidden: tuple[int, ...] = (128, 128, 128),
        actor_reach: float = 1.0,
        observes_impacts: bool = True,
    ) -> None:
        super().__init__()
        self.observes_impacts = bool(observes_impacts)
        action_low, action_high = np.asarray(action_low), np.asarray(action_high)
        if action_low.shape != action_high.shape or action_low.ndim != 2:
            raise ValueError("action_low and action_high must both be (n_contacts, action_dim)")
        if not actor_reach >= 1.0:
            raise ValueError(f"actor_reach must be at least 1, got {actor_reach}")
        self.actor_reach = float(actor_reach)
        self.n, self.action_dim = action_low.shape
        self.register_buffer("low", torch.as_tensor(action_low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(action_high, dtype=torch.float32))
        self.critic_shared = nn.Sequential(nn.Linear(OBS_DIM, critic_hidden), nn.Tanh())
        self.critic_heads = nn.ModuleList(
            nn.Sequential(
                nn.Linear(critic_hidden, critic_hidden), nn.Tanh(), nn.Linear(critic_hidden, 1)
            )
            for _ in range(self.n)
        )

        def actor() -> nn.Sequential:
            layers: list[nn.Module] = []
            width = OBS_DIM
            for h in actor_hidden:
                layers += [nn.Linear(width, h), nn.Tanh()]
                width = h
            layers += [nn.Linear(width, self.action_dim), nn.Tanh()]
            return nn.Sequential(*layers)

        self.actors = nn.ModuleList(actor() for _ in range(self.n))
        self.config = {
            "critic_hidden": critic_hidden,
            "actor_hidden": list(actor_hidden),
            "actor_reach": self.actor_reach,
            "observes_impacts": self.observes_impacts,
        }

    def observe(self, state: FallState, model: AbstractFallModel) -> np.ndarray:
        """This policy's input at `state` (`observe`, with or without the impact count)."""
        return observe(state, model, self.observes_impacts)

    def values(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, n) critic values."""
        h = self.critic_shared(obs)
        return torch.cat([head(h) for head in self.critic_heads], dim=1)

    def unit_actions(self, obs: torch.Tensor) -> torch.Tensor:
        """(B, n, action_dim) actor outputs in [-actor_reach, actor_reach], before clipping
        (the actors learn on these)."""
        return self.actor_reach * torch.stack([a(obs) for a in self.actors], dim=1)

    def unit_action(self, obs: torch.Tensor, contact: int) -> torch.Tensor:
        """(B, action_dim) actor `contact`'s actions in [-1, 1], as acted on."""
        return (self.actor_reach * self.actors[contact](obs)).clamp(-1.0, 1.0)

    def scale(self, unit: torch.Tensor, contact: torch.Tensor | int) -> torch.Tensor:
        low, high = self.low[contact], self.high[contact]
        return low + (unit + 1.0) * 0.5 * (high - low)

    def unscale(self, action: torch.Tensor, contact: torch.Tensor | int) -> torch.Tensor:
        low, high = self.low[contact], self.high[contact]
        return 2.0 * (action - low) / (high - low) - 1.0

    @torch.no_grad()
    def act(self, obs: np.ndarray, allowed: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        """Greedy decision: (contact, action, all critic values) for one observation."""
        x = torch.as_tensor(obs, dtype=torch.float32)[None]
        values = self.values(x)[0].numpy()
        contact = int(np.argmax(np.where(allowed, values, -np.inf)))
        unit = self.unit_action(x, contact)[0]
        return contact, self.scale(unit, contact).numpy().astype(float), values

    def greedy(self) -> GreedyMixture:
        """`act` on a NumPy copy of the present weights (see `GreedyMixture`)."""
        return GreedyMixture(self)

    # -- files ------------------------------------------------------------------------------
    def save(self, path: Path) -> None:
        torch.save(
            {
                "state": self.state_dict(),
                "config": self.config,
                "low": self.low.numpy(),
                "high": self.high.numpy(),
            },
            path,
        )

    @classmethod
    def load(cls, path: str | Path) -> MixtureOfActorCritics:
        path = Path(path)
        if path.is_dir():
            path = path / "policy.pt"
        if not path.is_file():
            raise FallsafeError(f"falling policy '{path}' does not exist")
        try:
            blob = load_torch(path)
            net = cls(
                blob["low"],
                blob["high"],
                blob["config"]["critic_hidden"],
                tuple(blob["config"]["actor_hidden"]),
                # files from before these settings
                blob["config"].get("actor_reach", 1.0),
                blob["config"].get("observes_impacts", True),
            )
            net.load_state_dict(blob["state"])
        except Exception as err:
            first = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise FallsafeError(
                f"'{path}' is not a falling policy (expected a mixture of actor-critics "
                f"saved by fallsafe train falling): {first}"
            ) from None
        return net


class GreedyMixture:
    """A mixture's greedy decision (`MixtureOfActorCritics.act`) in NumPy, on a copy of its
    float32 weights taken when this is made: the same contact and action to float32
    rounding, without PyTorch's per-call dispatch, which takes most of a decision's time
    for one observation. For a fixed policy (evaluation, the full body); training changes
    the network, not this copy."""

    def __init__(self, net: MixtureOfActorCritics) -> None:
        def weights(layer: nn.Linear) -> tuple[np.ndarray, np.ndarray]:
            return layer.weight.detach().numpy().copy(), layer.bias.detach().numpy().copy()

        self._shared = weights(net.critic_shared[0])
        heads = [(weights(h[0]), weights(h[2])) for h in net.critic_heads]
        self._head_w = np.stack([w for (w, _), _ in heads])  # (n, h, h)
        self._head_b = np.stack([b for (_, b), _ in heads])
        self._out_w = np.stack([w[0] for _, (w, _) in heads])  # (n, h)
        self._out_b = np.array([b[0] for _, (_, b) in heads], dtype=np.float32)
        self._actors = [numpy_forward(a) for a in net.actors]
        if any(actor is None for actor in self._actors):
            raise FallsafeError("a mixture's actors must be Linear and Tanh layers only")
        self._low, self._high = net.low.numpy().copy(), net.high.numpy().copy()
        self._reach = np.float32(net.actor_reach)
        self.observes_impacts = net.observes_impacts

    def observe(self, state: FallState, model: AbstractFallModel) -> np.ndarray:
        """This policy's input at `state` (as `MixtureOfActorCritics.observe`)."""
        return observe(state, model, self.observes_impacts)

    def values(self, obs: np.ndarray) -> np.ndarray:
        """(n,) critic values of one observation."""
        w, b = self._shared
        h = np.tanh(w @ obs + b)
        h = np.tanh(self._head_w @ h + self._head_b)
        return np.einsum("nj,nj->n", self._out_w, h) + self._out_b

    def act(self, obs: np.ndarray, allowed: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        """As `MixtureOfActorCritics.act`."""
        obs = np.asarray(obs, dtype=np.float32)
        values = self.values(obs)
        contact = int(np.argmax(np.where(allowed, values, -np.inf)))
        unit = np.clip(self._reach * self._actors[contact](obs), -1.0, 1.0)
        low, high = self._low[contact], self._high[contact]
        return contact, (low + (unit + 1.0) * 0.5 * (high - low)).astype(float), values


@dataclass
class Batch:
    """Transitions: obs (B, D), contact (B,), unit action (B, A), reward (B,),
    next obs (B, D), next allowed contacts (B, n), done (B,)."""

    obs: torch.Tensor
    contact: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    next_allowed: torch.Tensor
    done: torch.Tensor


def critic_targets(target: MixtureOfActorCritics, batch: Batch, gamma: float) -> torch.Tensor:
    """y = r at the end of a fall, else min(r, gamma max over allowed k of V'_k(s'))."""
    with torch.no_grad():
        v_next = target.values(batch.next_obs)
        v_next = torch.where(batch.next_allowed, v_next, torch.full_like(v_next, -torch.inf))
        best = v_next.max(dim=1).values
        bootstrap = torch.minimum(batch.reward, gamma * best)
        return torch.where(batch.done, batch.reward, bootstrap)


def update(
    net: MixtureOfActorCritics,
    target: MixtureOfActorCritics,
    critic_opt: torch.optim.Optimizer,
    actor_opt: torch.optim.Optimizer,
    batch: Batch,
    gamma: float = 1.0,
    tau: float = 0.005,
    graph: torch.Tensor | None = None,
) -> dict[str, float]:
    """One critic step, one CACLA actor step and a soft target update. `graph`: the
    contact graph (n, n), bool; given, the actors learn only actions whose target beats
    every allowed critic at s (the thesis's condition), else their own critic."""
    y = critic_targets(target, batch, gamma)
    values = net.values(batch.obs)
    v = values.gather(1, batch.contact[:, None])[:, 0]
    critic_loss = ((v - y) ** 2).mean()
    critic_opt.zero_grad()
    critic_loss.backward()
    critic_opt.step()

    baseline = v.detach()
    if graph is not None:
        pivot = batch.obs[:, 3 : 3 + N_CONTACTS].argmax(dim=1)  # observe's one-hot contact
        allowed = values.detach().masked_fill(~graph[pivot], -torch.inf)
        baseline = allowed.max(dim=1).values
    better = y > baseline  # CACLA: only actions that beat the critic
    actor_loss = torch.zeros(())
    if better.any():
        chosen = net.unit_actions(batch.obs[better])
        chosen = chosen[torch.arange(int(better.sum())), batch.contact[better]]
        actor_loss = ((chosen - batch.action[better]) ** 2).sum(dim=1).mean()
        actor_opt.zero_grad()
        actor_loss.backward()
        actor_opt.step()

    with torch.no_grad():
        for p, q in zip(net.parameters(), target.parameters(), strict=True):
            q.mul_(1.0 - tau).add_(tau * p)
    return {
        "critic_loss": float(critic_loss.detach()),
        "actor_loss": float(actor_loss.detach()),
        "better_fraction": float(better.float().mean()),
    }


def imitate(net: MixtureOfActorCritics, actor_opt: torch.optim.Optimizer, batch: Batch) -> float:
    """One step of the actors toward the batch's actions, each actor on its own contact's
    transitions; the squared error before the step."""
    chosen = net.unit_actions(batch.obs)[torch.arange(len(batch.contact)), batch.contact]
    loss = ((chosen - batch.action) ** 2).sum(dim=1).mean()
    actor_opt.zero_grad()
    loss.backward()
    actor_opt.step()
    return float(loss.detach())
