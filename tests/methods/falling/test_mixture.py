import copy

import numpy as np
import pytest
import torch

from fallsafe.errors import FallsafeError
from fallsafe.methods.falling.abstract import N_CONTACTS, AbstractFallModel, FallState
from fallsafe.methods.falling.mixture import (
    OBS_DIM,
    Batch,
    MixtureOfActorCritics,
    critic_targets,
    imitate,
    observe,
    update,
)
from fallsafe.methods.falling.train import new_mixture

MODEL = AbstractFallModel()


def _batch(n: int, reward: float, done: bool, contact: int = 6) -> Batch:
    g = torch.Generator().manual_seed(0)
    return Batch(
        obs=torch.randn(n, OBS_DIM, generator=g),
        contact=torch.full((n,), contact),
        action=torch.rand(n, 3, generator=g) * 2 - 1,
        reward=torch.full((n,), reward),
        next_obs=torch.randn(n, OBS_DIM, generator=g),
        next_allowed=torch.ones(n, N_CONTACTS, dtype=torch.bool),
        done=torch.full((n,), done),
    )


class _FixedCritics(MixtureOfActorCritics):
    def __init__(self, values):
        super().__init__(np.zeros((N_CONTACTS, 3)), np.ones((N_CONTACTS, 3)))
        self.fixed = torch.tensor(values, dtype=torch.float32)

    def values(self, obs):
        return self.fixed.expand(len(obs), -1)


def test_architecture():
    net = new_mixture(MODEL)
    assert len(net.critic_heads) == len(net.actors) == 8
    assert net.critic_shared[0].out_features == 32  # one first layer for all critics
    widths = [m.out_features for m in net.actors[0] if isinstance(m, torch.nn.Linear)]
    assert widths == [128, 128, 128, 3]
    out = net.values(torch.zeros(5, OBS_DIM))
    assert out.shape == (5, 8)


def test_critic_target_is_the_min_backup():
    values = [0.2, 0.9, 0.5, 0.1, 0.3, 0.4, 0.6, 0.7]
    target = _FixedCritics(values)
    # gamma * max V' = 0.81: a small reward is the target, a large one is capped by it.
    low = critic_targets(target, _batch(4, 0.5, done=False), gamma=0.9)
    high = critic_targets(target, _batch(4, 0.95, done=False), gamma=0.9)
    np.testing.assert_allclose(low.numpy(), 0.5)
    np.testing.assert_allclose(high.numpy(), 0.81, rtol=1e-6)
    # Only contacts the graph allows next count; the end of a fall takes the reward.
    b = _batch(4, 0.95, done=False)
    b.next_allowed[:, 1] = False
    np.testing.assert_allclose(critic_targets(target, b, 0.9).numpy(), 0.9 * 0.7, rtol=1e-6)
    np.testing.assert_allclose(critic_targets(target, _batch(4, 0.95, True), 0.9).numpy(), 0.95)


def _step(net, reward, contact=6, graph=None, pivot=None):
    target = copy.deepcopy(net)
    critic_opt = torch.optim.SGD(
        [*net.critic_shared.parameters(), *net.critic_heads.parameters()], lr=0.0
    )
    actor_opt = torch.optim.SGD(net.actors.parameters(), lr=0.1)
    before = [p.clone() for p in net.actors.parameters()]
    batch = _batch(16, reward, done=True, contact=contact)
    if pivot is not None:  # the contact the body pivots on at s, as observe writes it
        batch.obs[:, 3 : 3 + N_CONTACTS] = 0.0
        batch.obs[:, 3 + pivot] = 1.0
    stats = update(net, target, critic_opt, actor_opt, batch, graph=graph)
    moved = [not torch.equal(a, b) for a, b in zip(before, net.actors.parameters(), strict=True)]
    return stats, moved, batch


def test_cacla_moves_the_actor_only_after_a_positive_temporal_difference():
    torch.manual_seed(0)
    net = new_mixture(MODEL)
    with torch.no_grad():  # every critic says 0.5
        for head in net.critic_heads:
            head[-1].weight.zero_()
            head[-1].bias.fill_(0.5)
    stats, moved, _ = _step(net, reward=0.2)  # worse than expected
    assert stats["better_fraction"] == 0.0 and not any(moved)

    stats, moved, batch = _step(net, reward=0.9)  # better than expected
    assert stats["better_fraction"] == 1.0
    per_actor = np.array(moved).reshape(N_CONTACTS, -1).any(axis=1)
    assert per_actor.tolist() == [i == 6 for i in range(N_CONTACTS)]  # only the chosen one
    before_net = copy.deepcopy(net)  # and toward the action taken
    _step(net, reward=0.9)
    with torch.no_grad():
        err = lambda m: ((m.actors[6](batch.obs) - batch.action) ** 2).sum()  # noqa: E731
        assert err(net) < err(before_net)


def test_the_thesis_condition_moves_an_actor_only_past_every_allowed_critic():
    torch.manual_seed(0)
    net = new_mixture(MODEL)
    with torch.no_grad():  # the taken contact's critic says 0.5, another's 0.8
        for k, head in enumerate(net.critic_heads):
            head[-1].weight.zero_()
            head[-1].bias.fill_(0.8 if k == 2 else 0.5)
    graph = torch.zeros(N_CONTACTS, N_CONTACTS, dtype=torch.bool)
    graph[5, [2, 6]] = True  # from contact 5, contacts 2 and 6 may follow
    # 0.7 beats the taken critic (0.5) but not the best allowed one (0.8)
    assert _step(net, 0.7, pivot=5)[0]["better_fraction"] == 1.0
    stats, moved, _ = _step(net, 0.7, graph=graph, pivot=5)
    assert stats["better_fraction"] == 0.0 and not any(moved)
    assert _step(net, 0.9, graph=graph, pivot=5)[0]["better_fraction"] == 1.0
    # from another pivot contact 2 may not follow: the taken critic is the best allowed
    graph[0, 6] = True
    assert _step(net, 0.7, graph=graph, pivot=0)[0]["better_fraction"] == 1.0
    # the pivot is read where observe writes it
    obs = torch.as_tensor(observe(FallState(0.2, 3.0, 0.16, contact=5), MODEL))
    assert int(obs[3 : 3 + N_CONTACTS].argmax()) == 5


def test_imitation_brings_each_actor_to_its_own_contacts_actions():
    torch.set_num_threads(1)  # small networks: more threads only contend
    torch.manual_seed(0)
    net = new_mixture(MODEL)
    batch = _batch(64, reward=0.5, done=True, contact=2)
    batch.contact[32:] = 5  # two contacts, two targets
    batch.action[:32], batch.action[32:] = torch.tensor([0.5, -0.3, 0.8]), -0.6
    untouched = copy.deepcopy(net.actors[0].state_dict())
    opt = torch.optim.Adam(net.actors.parameters(), lr=1e-3)
    errors = [imitate(net, opt, batch) for _ in range(300)]
    assert errors[-1] < 0.05 * errors[0]
    with torch.no_grad():
        assert torch.allclose(net.actors[2](batch.obs[:32]), batch.action[:32], atol=0.1)
        assert torch.allclose(net.actors[5](batch.obs[32:]), batch.action[32:], atol=0.1)
    for name, value in net.actors[0].state_dict().items():  # no transitions: no change
        assert torch.equal(value, untouched[name])


def _edge_after_imitation(reach: float, steps: int) -> float:
    """How close to the box's edge actor 3 acts after imitating edge actions."""
    torch.manual_seed(0)
    net = new_mixture(MODEL, actor_reach=reach)
    batch = _batch(64, reward=0.5, done=True, contact=3)
    # Exploration beyond the edge of the box that did well: shortest leg, longest stopper.
    batch.action[:] = torch.tensor([-1.1, 1.1, 1.1])
    opt = torch.optim.Adam(net.actors.parameters(), lr=1e-3)
    for _ in range(steps):
        imitate(net, opt, batch)
    with torch.no_grad():
        acted = net.unit_action(batch.obs, 3)
    return float((acted - batch.action.clamp(-1.0, 1.0)).abs().max())


def test_an_actor_with_reach_above_one_acts_at_the_box_edge_that_a_tanh_only_nears():
    torch.set_num_threads(1)
    assert _edge_after_imitation(1.25, 300) < 1e-6  # clipped onto the edge exactly
    assert _edge_after_imitation(1.0, 300) > 1e-4  # a tanh in [-1, 1] only nears it


def test_actions_beyond_the_reach_are_clipped_to_the_box():
    net = new_mixture(MODEL, actor_reach=1.5)
    with torch.no_grad():
        net.actors[4][-2].bias.fill_(100.0)  # saturate every output
    obs = observe(FallState(0.2, 3.0, 0.16, contact=1), MODEL)
    contact, action, _ = net.act(obs, np.eye(N_CONTACTS)[4] > 0)
    assert contact == 4
    np.testing.assert_allclose(action, MODEL.action_high(4), rtol=1e-6)
    with pytest.raises(ValueError, match="actor_reach"):
        new_mixture(MODEL, actor_reach=0.5)


def test_act_respects_the_contact_graph_and_the_action_box():
    net = new_mixture(MODEL)
    state = FallState(0.2, 3.0, 0.16, contact=4)  # on the knees: elbows, hands or head
    allowed = MODEL.graph[4]
    contact, action, values = net.act(observe(state, MODEL), allowed)
    assert allowed[contact]
    assert np.all(action >= MODEL.action_low(contact) - 1e-6)
    assert np.all(action <= MODEL.action_high(contact) + 1e-6)
    assert values.shape == (N_CONTACTS,)


def test_save_load_round_trip_and_bad_file(tmp_path):
    net = new_mixture(MODEL)
    net.save(tmp_path / "policy.pt")
    again = MixtureOfActorCritics.load(tmp_path)
    x = torch.randn(3, OBS_DIM)
    assert torch.equal(net.values(x), again.values(x))
    (tmp_path / "bad.pt").write_text("not a policy")
    with pytest.raises(FallsafeError, match="not a falling policy"):
        MixtureOfActorCritics.load(tmp_path / "bad.pt")
    with pytest.raises(FallsafeError, match="does not exist"):
        MixtureOfActorCritics.load(tmp_path / "missing.pt")


@pytest.mark.parametrize("reach", [1.0, 1.5])
def test_the_numpy_copy_decides_as_the_network_and_keeps_its_weights(reach):
    torch.manual_seed(0)
    net = new_mixture(MODEL, actor_reach=reach)
    greedy = net.greedy()
    rng = np.random.default_rng(0)
    for _ in range(50):
        obs = rng.normal(size=OBS_DIM).astype(np.float32)
        allowed = rng.random(N_CONTACTS) < 0.5
        allowed[rng.integers(N_CONTACTS)] = True
        contact, action, values = net.act(obs, allowed)
        same_contact, same_action, same_values = greedy.act(obs, allowed)
        assert same_contact == contact
        np.testing.assert_allclose(same_action, action, atol=1e-5)
        np.testing.assert_allclose(same_values, values, atol=1e-5)
    # Training the network afterwards leaves the copy as it was.
    before = greedy.act(obs, allowed)[1]
    with torch.no_grad():
        for p in net.parameters():
            p.add_(1.0)
    assert np.array_equal(greedy.act(obs, allowed)[1], before)
    assert not np.allclose(net.act(obs, allowed)[1], before)


def test_a_policy_without_the_impact_count_keeps_that_input_through_a_save(tmp_path):
    state = FallState(0.2, 3.0, 0.16, contact=1, impacts=2)
    counting = new_mixture(MODEL)
    assert counting.observe(state, MODEL)[-1] == pytest.approx(2 / MODEL.max_contacts)
    blind = new_mixture(MODEL, observes_impacts=False)
    obs = blind.observe(state, MODEL)
    assert obs[-1] == 0.0
    np.testing.assert_array_equal(obs[:-1], counting.observe(state, MODEL)[:-1])
    blind.save(tmp_path / "policy.pt")
    again = MixtureOfActorCritics.load(tmp_path)
    assert again.observe(state, MODEL)[-1] == 0.0
    assert again.greedy().observe(state, MODEL)[-1] == 0.0
