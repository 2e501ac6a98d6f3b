import json

import pytest

from fallsafe.cli import main
from fallsafe.methods.falling.abstract import AbstractFallModel
from fallsafe.methods.falling.train import new_mixture

KEYS = (
    "policy_mean_reward", "dp_mean_reward", "policy_mean_max_impulse", "dp_mean_max_impulse",
    "policy_better_fraction", "policy_ms", "ik_ms", "dp_ms", "scenarios",
)  # fmt: skip


@pytest.fixture
def policy(tmp_path):
    path = tmp_path / "policy.pt"
    new_mixture(AbstractFallModel()).save(path)
    return path


@pytest.mark.slow
def test_evaluate_falling_writes_the_comparison(policy, tmp_path, capsys):
    out = tmp_path / "eval"
    main(["evaluate", "falling", "--policy", str(policy), "--states", "4", "--out", str(out)])
    report = json.loads((out / "falling.json").read_text())
    assert all(k in report for k in KEYS)
    assert report["states"] == 4 and 0 < report["dp_mean_reward"] <= 1
    rows = {(r["scenario"], r["controller"]) for r in report["scenarios"]}
    assert len(rows) == 9 and ("one_foot", "policy") in rows
    assert (out / "rewards.png").stat().st_size > 1000
    assert (out / "scenarios.png").stat().st_size > 1000
    assert "time per decision" in capsys.readouterr().out


def test_falling_commands_refuse_bad_input(fails, policy, tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_text("nonsense")
    fails(["evaluate", "falling", "--policy", str(bad)], "not a falling policy")
    fails(["evaluate", "falling", "--policy", str(policy), "--states", "0"], "--states")
    config = tmp_path / "c.yaml"
    config.write_text("iterations: 10\nlearnin_rate: 0.1\n")
    run = tmp_path / "r"
    fails(["train", "falling", "--config", str(config), "--out", str(run)], "learnin_rate")
    assert not run.exists()
    fails(["train", "falling", "--iterations", "0", "--out", str(run)], "iterations")
