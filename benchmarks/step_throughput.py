"""Step throughput of fallsafe/ComanStand-v0 with random actions, three ways, side by side:

(a) physics alone: `mujoco.rollout` of the same model and controls, no Python per step;
(b) fallsafe's BatchedVecEnv (N copies in one process, physics in threads);
(c) Stable-Baselines3's SubprocVecEnv of the same task (one process per copy).

All in env steps per second (one env step = frame_skip physics steps). Ratios b/a and
b/c go to benchmarks/results/step_throughput.json. Targets: b/a >= 0.8, b/c >= 3.

    python benchmarks/step_throughput.py --envs 16 --steps 300
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import mujoco
import numpy as np
from mujoco import rollout

import fallsafe  # noqa: F401
from fallsafe.evaluate.executor import default_workers
from fallsafe.learn.vec_env import BatchedVecEnv

TASK = "fallsafe/ComanStand-v0"


def physics_alone(n: int, steps: int, threads: int, seed: int) -> float:
    env = gym.make(TASK).unwrapped
    env.reset(seed=seed)
    model, frame_skip = env.model, env.frame_skip
    state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros(mujoco.mj_stateSize(model, state_spec))
    mujoco.mj_getState(model, env.data, state, state_spec)
    rng = np.random.default_rng(seed)
    # The same controls the env would write: servo targets around the stance, no motor torque.
    ctrl = np.zeros((n, steps * frame_skip, model.nu))
    servos = [model.actuator(f"{j}_servo").id for j in env.action_names]
    targets = env.initial_qpos()[env._qadr] + env.action_scale * rng.uniform(-1, 1, (n, steps, 23))
    ctrl[:, :, servos] = np.repeat(targets, frame_skip, axis=1)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    initial = np.repeat(state[None], n, axis=0)
    with rollout.Rollout(nthread=threads if threads > 1 else 0) as r:
        start = time.perf_counter()
        r.rollout(model, datas, initial, ctrl)
        elapsed = time.perf_counter() - start
    return n * steps / elapsed


def step_vec(vec, n: int, steps: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, n, 23))
    vec.reset()
    start = time.perf_counter()
    for t in range(steps):
        vec.step(actions[t])
    elapsed = time.perf_counter() - start
    vec.close()
    return n * steps / elapsed


def make_subproc(n: int):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    return SubprocVecEnv([lambda: gym.make(TASK) for _ in range(n)], start_method="fork")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    threads = default_workers()
    rows = {"a_physics_alone": [], "b_batched_vec_env": [], "c_subproc_vec_env": []}
    # Interleave the three so machine noise hits each alike.
    for r in range(args.repeats):
        rows["a_physics_alone"].append(physics_alone(args.envs, args.steps, threads, args.seed + r))
        vec = BatchedVecEnv(TASK, n=args.envs, threads=threads, seed=args.seed + r)
        rows["b_batched_vec_env"].append(step_vec(vec, args.envs, args.steps, args.seed + r))
        rows["c_subproc_vec_env"].append(
            step_vec(make_subproc(args.envs), args.envs, args.steps, args.seed + r)
        )
    best = {k: max(v) for k, v in rows.items()}
    result = {
        "budget": {
            "envs": args.envs,
            "steps": args.steps,
            "repeats": args.repeats,
            "threads": threads,
            "frame_skip": gym.make(TASK).unwrapped.frame_skip,
        },
        "env_steps_per_s": rows,
        "best_env_steps_per_s": best,
        "ratio_b_over_a": best["b_batched_vec_env"] / best["a_physics_alone"],
        "ratio_b_over_c": best["b_batched_vec_env"] / best["c_subproc_vec_env"],
        "targets": {"b_over_a": 0.8, "b_over_c": 3.0},
    }
    from _common import write

    path = write("step_throughput.json", result)
    print({k: round(v, 3) for k, v in result.items() if k.startswith("ratio")}, best, "->", path)


if __name__ == "__main__":
    main()
