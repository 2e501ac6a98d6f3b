import json

import numpy as np
import pytest

from fallsafe.bodies import coman
from fallsafe.learn.policy import load_policy
from fallsafe.policies import shipped
from fallsafe.sim import Push
from fallsafe.tasks.coman_balance import ComanBalance


def _survived(env, act, direction_deg: float, magnitude: float, seeds=range(3)) -> float:
    wins = []
    for seed in seeds:
        push = Push(coman.TORSO, np.radians(direction_deg), magnitude, 0.2, 0.5)
        obs, _ = env.reset(seed=seed, options={"pushes": [push]})
        while True:
            obs, _, terminated, truncated, _ = env.step(act(obs))
            if terminated or truncated:
                break
        wins.append(not terminated)
    return float(np.mean(wins))


def test_the_shipped_stepping_policy_recovers_a_forward_push_beyond_the_lqr_by_stepping():
    folder = shipped("balance/stepping-adaptive")
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["config"]["problem"] == "stepping"
    policy = load_policy(folder)
    env = ComanBalance(**manifest["task_kwargs"])
    # 100 N forward: the LQR alone falls from 80 N.
    lqr_alone = ComanBalance(**(manifest["task_kwargs"] | {"model_based": "lqr"}))
    assert _survived(lqr_alone, lambda obs: np.zeros(12), 0.0, 100.0) == 0.0
    assert _survived(env, policy.act, 0.0, 100.0) == 1.0
    assert env.stepper.steps and not env.stepper.steps[0].closing  # it stepped


@pytest.mark.slow
@pytest.mark.parametrize("name", ["postural-adaptive", "stepping-uniform"])
def test_a_shipped_policy_reproduces_its_manifests_region(name):
    from fallsafe.evaluate import evaluate_region
    from fallsafe.methods.balance.config import BalanceConfig
    from fallsafe.methods.balance.train import evaluation_protocol

    folder = shipped(f"balance/{name}")
    manifest = json.loads((folder / "manifest.json").read_text())
    config = BalanceConfig(**manifest["config"])
    region = evaluate_region(evaluation_protocol(str(folder), config, config.final_trials))
    assert region.max_force_N == manifest["metrics"]["region"]["max_force_N"]
