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


@pytest.mark.parametrize("method", ["naive", "uniform", "adaptive"])
def test_shipped_stepping_policies_recover_a_diagonal_push_the_controllers_alone_cannot(method):
    folder = shipped(f"balance/stepping-{method}")
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["config"]["problem"] == "stepping"
    policy = load_policy(folder)
    env = ComanBalance(**manifest["task_kwargs"])
    # 70 N at 45 deg: the LQR, with or without the stepper, falls from 60 N there.
    stepper_alone = ComanBalance(model_based="stepping")
    assert _survived(stepper_alone, lambda obs: np.zeros(12), 45.0, 70.0) == 0.0
    assert _survived(env, policy.act, 45.0, 70.0) == 1.0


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
