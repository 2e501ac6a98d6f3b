"""The exoskeleton's recovery policy (thesis 4.3): PPO on fallsafe/AssistedWalk-v0.

The device is the agent: it sees its own sensors only, adds hip torques (saturated at the
design's limit) while the human policy keeps walking, and is rewarded for keeping the
gait (the thesis's reward, `fallsafe.tasks.assisted_walk`). Each training episode walks
`episode_seconds` with one 50 ms pelvis push at a random time from 1 s on, direction
uniform over 360 deg and magnitude uniform in [`push_min`, `push_max`] N, or, with
`push_boundary`, the human alone's largest survived force in that direction times a
factor uniform in `push_scale` (pushes where the human's own recovery is marginal, where
a device can change the outcome); the device acts from the
push's onset (`switch: push`), which is where a predictor that fires at once would turn
it on, or `switch_delay` s after it (a push detector of that latency), or from the
predictor's firing (`switch: predictor` with `predictor` set). The device decides its
torques as it goes, or with `plan_pieces` chooses one torque plan at each switch-on.
MLP 64 x 64 (thesis); checkpoints every `checkpoint_every` iterations and resumes.
"""

from __future__ import annotations

from typing import Any

from fallsafe.errors import FallsafeError
from fallsafe.files import read_json
from fallsafe.learn.ppo_run import PPORun
from fallsafe.learn.vec_env import BatchedVecEnv
from fallsafe.tasks import ASSISTED_WALK


class RecoveryTraining(PPORun):
    """`run()` trains and writes policy.zip, curve.json and manifest.json into `out`."""

    method = "recovery"
    task = ASSISTED_WALK

    def task_kwargs(self) -> dict[str, Any]:
        c = self.config
        kwargs = {
            **c.design(),
            "human_policy": c.human_policy,
            "switch": c.switch,
            "switch_delay": c.switch_delay,
            "push_max": c.push_max,
            "push_min": c.push_min,
            "episode_seconds": c.episode_seconds,
            "skip_idle": c.skip_idle,
            "action_repeat": c.action_repeat,
            "switch_clock": c.switch_clock,
            "plan_pieces": c.plan_pieces,
        }
        if c.predictor is not None:
            kwargs["predictor"] = c.predictor
        if c.push_boundary is not None:
            kwargs["push_boundary"] = read_boundary(c.push_boundary)
            kwargs["push_scale"] = list(c.push_scale)
        return kwargs

    def make_env(self, seed: int) -> BatchedVecEnv:
        from fallsafe.tasks.assisted_walk import AssistedWalk, load_human

        c = self.config
        human, options = load_human(c.human_policy)  # one copy serves every env
        kwargs = {k: v for k, v in self.task_kwargs().items() if k != "human_policy"}
        env = BatchedVecEnv(
            [
                lambda: AssistedWalk(human=human, human_options=options, **kwargs)
                for _ in range(c.n_envs)
            ],
            threads=c.threads,
            seed=seed,
        )
        env.max_episode_steps = int(round(c.episode_seconds / env.envs[0].dt)) + 1
        return env


def read_boundary(path: str) -> dict[str, list[float]]:
    """The directions and largest survived forces of the region in `path`: a region.json,
    or a results file holding one under "region" (gait.json)."""
    from fallsafe.tasks.human_walk import boundary_table

    data = read_json(path, "push_boundary region")
    if not isinstance(data, dict):
        data = {}  # not a results object: refused below
    region = data if "max_force_N" in data else data.get("region")
    if not isinstance(region, dict):
        raise FallsafeError(
            f"push_boundary {path}: expected a region.json, or a file with a 'region' entry"
        )
    boundary_table(region)  # the same checks the task makes, before training starts
    return {k: [float(v) for v in region[k]] for k in ("directions_deg", "max_force_N")}
