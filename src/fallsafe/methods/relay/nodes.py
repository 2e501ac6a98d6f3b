"""Training one relay node (thesis 3.3): its environment and relay objective, PPO rounds
until it solves its own start, its success check and its threshold on the value.

`NodeTraining` is a part of `RelayTraining` (`fallsafe.methods.relay.train`): it reads
the run's config, graph, sample count and random generator."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO

from fallsafe.errors import FallsafeError
from fallsafe.learn.ppo import PPOSettings, new_ppo
from fallsafe.learn.reward_scale import return_statistics, scaled_rewards
from fallsafe.learn.vec_env import BatchedVecEnv
from fallsafe.methods.relay.checkpoint import NodeInTraining
from fallsafe.methods.relay.graph import RelayNode, run_episodes
from fallsafe.methods.relay.objective import RelayObjective
from fallsafe.methods.relay.threshold import (
    THRESHOLD_DRAW,
    fit_threshold,
    label_states,
    rollout_failed,
)
from fallsafe.methods.relay.values import refit_value, values
from fallsafe.tasks.relay import Gaussian, RelayStartMixin


def make_task(task: str, start: Gaussian | None = None) -> gym.Env:
    """The relay task `task` (its episodes starting from `start`, or its own start)."""
    try:
        env = gym.make(task)
    except gym.error.Error as err:
        raise FallsafeError(f"relay task '{task}': {err}") from None
    if not isinstance(env.unwrapped, RelayStartMixin):
        raise FallsafeError(f"task '{task}' is not a relay task (see fallsafe.tasks.relay)")
    if start is not None:
        env.unwrapped.start = start
    return env


class NodeTraining:
    """Node training of a `RelayTraining` run."""

    def node_env(self, start: Gaussian, parent: int | None, relay: bool, seed: int):
        c = self.config

        def make():
            env = make_task(c.task, start)
            return env if parent is None else self.relay_objective(env, parent, relay)

        envs = BatchedVecEnv(
            [make for _ in range(c.n_envs)], seed=seed, max_episode_steps=self._episode_steps()
        )
        # Rewards scaled by the running spread of the returns: the critic then learns
        # values of order one, whatever the task's reward or the alpha V_parent bonus
        # (30 times a raw value is thousands, which SB3's clipped value updates learn far
        # too slowly). Each node's value, threshold and handover test share that scale.
        return scaled_rewards(envs, c.gamma)

    def relay_objective(self, env: gym.Env, parent: int, relay: bool) -> RelayObjective:
        """`env` ending, rewarded, in node `parent`'s good zone (module objective)."""
        c = self.config
        node = self.graph.nodes[parent]
        return RelayObjective(env, node, c.alpha, relay)

    def _episode_steps(self) -> int:
        spec = gym.spec(self.config.task)
        return spec.max_episode_steps or getattr(self.probe, "episode_steps", 1000)

    def new_model(self, env, net: list[int] | None = None) -> PPO:
        c = self.config
        settings = PPOSettings.of(c, net=net or c.net)
        return new_ppo(env, settings, c.seed, self.tensorboard_log)

    def train_node(
        self,
        start: Gaussian,
        parent: int | None,
        relay: bool,
        chain: int,
        steps: int | None = None,
        retry: bool = False,
    ) -> RelayNode:
        """A node's policy: `steps` PPO steps if given (NR: as many as AUTO's node), else
        steps_per_node at a time until node_success of node_check_episodes from `start`
        succeed (a child: reach the parent's good zone), at most node_rounds times.

        With `retry` (AUTO's children), a node that solves less than half of node_success
        after its rounds was given a start beyond its reach: its start moves halfway back
        to its parent's and it trains its rounds again, warm-started, up to node_retries
        times (on the hopper get-up, nodes from starts 0.06-0.1 of the box further than
        their parent's succeeded 0% after 600k steps, and the chain went on from them).

        The node in training is saved after every round (`node_in_training/`); a resumed
        run goes on from there, with the start it was training from."""
        c = self.config
        index = len(self.graph.nodes)
        saved = NodeInTraining.load(self.out, index) if self.resumed else None
        env = self.node_env(saved.start if saved else start, parent, relay, c.seed + 101 * index)
        if saved is None:
            model, trained, rounds_done, finished = self.new_model(env), 0, 0, False
            retries, rate = 0, None
        else:
            start, model = saved.start, saved.policy(self.out, env)
            trained, rounds_done, finished = saved.trained, saved.rounds, saved.finished
            retries, rate = saved.retries, saved.success_rate
            self.samples = saved.samples
            self.wall_before += saved.wall_time_s - self.wall_time()
            self.log(f"node {index}: resuming after {trained} steps")
        retry = retry and parent is not None and c.node_retries > 0
        rounds = -(-steps // c.steps_per_node) if steps else c.node_rounds
        while True:
            for round_ in range(rounds_done + 1, rounds + 1):
                if finished:
                    break
                chunk = min(c.steps_per_node, steps - trained) if steps else c.steps_per_node
                model.learn(chunk, reset_num_timesteps=False)
                trained += chunk
                if not steps and (round_ < rounds or retry):  # the last: whether to retry
                    rate = self.node_success_rate(model, start, parent, relay)
                    self.log(f"node {index}: {trained} steps, {rate:.0%} from its start")
                    finished = rate >= c.node_success
                state = NodeInTraining(
                    node=index,
                    start=start,
                    trained=trained,
                    rounds=round_,
                    finished=finished,
                    samples=self.samples,
                    wall_time_s=self.wall_time(),
                    return_rms=return_statistics(env),
                    retries=retries,
                    success_rate=rate,
                )
                self._save_node_in_training(state, model)
            within_reach = finished or rate is None or rate >= c.node_success / 2
            if not retry or within_reach or retries >= c.node_retries:
                break
            home = self.graph.nodes[parent].start.mean
            start = Gaussian(self.probe.project((start.mean + home) / 2), start.std)
            retries, rounds_done = retries + 1, 0
            for e in env.venv.envs:
                e.unwrapped.start = start
            self.log(f"node {index}: {rate:.0%} from its start; retried halfway to its parent's")
        self.samples += trained
        # The zone's scale comes with the threshold (compute_threshold).
        return RelayNode(
            start,
            parent,
            model,
            samples=trained,
            chain=chain,
            zone_radius=c.zone_radius,
            return_scale=float(np.sqrt(env.ret_rms.var + env.epsilon)),
        )

    def _save_node_in_training(self, state: NodeInTraining, model: PPO) -> None:
        if not (self.out / "checkpoint.json").exists():  # the first node: resumable too
            self.save_checkpoint()
        state.save(self.out, model)

    def node_success_rate(
        self, model: PPO, start: Gaussian, parent: int | None, relay: bool
    ) -> float:
        """The share of node_check_episodes from `start` that `model` solves."""
        c = self.config
        env = make_task(c.task, start)
        if parent is not None:
            env = self.relay_objective(env, parent, relay)
        act = lambda obs: model.predict(obs, deterministic=True)[0]  # noqa: E731
        result = run_episodes(env, act, c.node_check_episodes, int(self.rng.integers(2**31)))
        self.samples += result["steps"]
        if parent is not None:  # which successes the child earned, which its start gave
            self.log(f"  of its checks {result['at_start_rate']:.0%} started in the parent's zone")
        return result["success_rate"]

    def compute_threshold(self, node: RelayNode, relay: bool) -> None:
        """ComputeThreshold (module threshold), with V refit by regression if asked.

        States come from the node's start with 1.5 times its covariance; while every one
        of them is good, the policy handles more than that, and the draw widens (doubling
        the covariance, up to `threshold_widening` times 1.5) so the tree finds where good
        states end. The node's zone widens with it: its threshold was checked there."""
        c = self.config
        factor, widest = THRESHOLD_DRAW, THRESHOLD_DRAW * c.threshold_widening
        while True:
            states, returns, discounted, failed = self._threshold_rollouts(node, relay, factor)
            good = label_states(returns, failed, c.good_margin)
            if not good.all() or factor >= widest:
                break
            factor = min(2 * factor, widest)
        node.threshold = fit_threshold(
            values(node.model, self.probe, states), good, c.threshold_rule, factor
        )
        box = self.probe.state_high - self.probe.state_low
        node.zone_std = np.maximum(node.start.std * np.sqrt(factor), 0.02 * box)
        if c.refit_value:
            node.threshold_before_refit = node.threshold
            refit_value(node.model, self.probe, states, discounted)
            node.return_scale = 1.0  # regressed on raw returns
            node.threshold = fit_threshold(
                values(node.model, self.probe, states), good, c.threshold_rule, factor
            )

    def _threshold_rollouts(
        self, node: RelayNode, relay: bool, factor: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(states, returns, discounted returns, failed) of the node's policy from states
        drawn with `factor` times its start's covariance."""
        c = self.config
        states = np.array(
            [
                self.probe.project(s)
                for s in node.start.widened(factor).sample(self.rng, c.threshold_states)
            ]
        )
        env = make_task(c.task)
        # A relaying child fails unless it hands over, a time-out included.
        child = node.parent is not None and relay
        if node.parent is not None:
            env = self.relay_objective(env, node.parent, relay)
        returns, discounted, failed = [], [], []
        for s in states:
            env.unwrapped.start = Gaussian(s, np.zeros_like(s))
            obs, _ = env.reset(seed=int(self.rng.integers(2**31)))
            total, disc, k, done = 0.0, 0.0, 0, False
            while not done:
                action, _ = node.model.predict(obs, deterministic=True)
                obs, r, terminated, truncated, info = env.step(action)
                total += r
                disc += c.gamma**k * r
                k += 1
                done = terminated or truncated
            self.samples += k
            returns.append(total)
            discounted.append(disc)
            failed.append(rollout_failed(terminated, info.get("handed_over", False), child))
        return states, np.array(returns), np.array(discounted), np.array(failed)
