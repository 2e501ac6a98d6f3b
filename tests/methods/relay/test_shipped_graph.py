import gymnasium as gym
import numpy as np

from fallsafe.methods.relay import RelayGraph
from fallsafe.methods.relay.graph import run_episodes
from fallsafe.methods.relay.train import make_task
from fallsafe.policies import shipped
from fallsafe.tasks import CARTPOLE_SWINGUP, HOPPER_GETUP_V0


def test_shipped_cartpole_graph_swings_up_and_balances_from_hanging():
    """The shipped AUTO graph loads, hands over along its chain down to the root, and
    solves the task from the hanging start (upright over the rail's middle for the last
    1 s), where doing nothing earns almost nothing."""
    graph = RelayGraph.load(shipped("relay/cartpole-auto"))
    assert graph.task == CARTPOLE_SWINGUP and len(graph.nodes) >= 2
    env = gym.make(CARTPOLE_SWINGUP)
    controller = graph.controller()
    relayed = run_episodes(env, controller.act, 2, seed=10_000, reset=controller.reset)
    assert controller.handovers and controller.current == 0  # relayed to the root
    assert relayed["success_rate"] == 1.0
    still = run_episodes(env, lambda obs: np.zeros(env.action_space.shape), 1, seed=10_000)
    assert relayed["mean_return"] > 100.0 > 10 * max(still["mean_return"], 1.0)


def test_two_nodes_of_the_shipped_graph_succeed_from_more_starts_than_the_root_alone():
    """The shipped cart-pole graph's root and first child, as a two-node graph, solve more
    of the 20 starts drawn from the child's distribution (the pole about 20 deg off and
    moving) than the root's policy alone (measured: 20 against 11)."""
    graph = RelayGraph.load(shipped("relay/cartpole-auto"))
    root, child = graph.nodes[:2]
    env = make_task(graph.task, child.start)
    alone = run_episodes(env, lambda obs: root.model.predict(obs, deterministic=True)[0], 20, 0)
    controller = RelayGraph(graph.task, [root, child]).controller()
    relayed = run_episodes(env, controller.act, 20, 0, reset=controller.reset)
    assert relayed["success_rate"] > alone["success_rate"] + 0.1


def test_shipped_hopper_graph_earns_more_from_lying_than_doing_nothing():
    """The shipped hopper get-up graph (10 nodes) loads and, from lying on its back, where
    no node's zone reaches, picks the nearest node and earns far more than lying still (its
    manifest records 0% success: it does not hop 1 m). Picking by the largest margin there
    chose a node that earns 338 on this episode."""
    graph = RelayGraph.load(shipped("relay/hopper-auto"))
    assert graph.task == HOPPER_GETUP_V0 and len(graph.nodes) == 10
    env = gym.make(HOPPER_GETUP_V0)
    controller = graph.controller()
    relayed = run_episodes(env, controller.act, 1, seed=10_000, reset=controller.reset)
    still = run_episodes(env, lambda obs: np.zeros(env.action_space.shape), 1, seed=10_000)
    assert relayed["mean_return"] > 800.0 > 80 * max(still["mean_return"], 1.0)
