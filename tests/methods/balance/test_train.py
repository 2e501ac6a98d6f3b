import json
import zipfile

import numpy as np
import pytest

from fallsafe.cli import main
from fallsafe.errors import FallsafeError
from fallsafe.methods.balance import BalanceConfig, BalanceTraining
from fallsafe.methods.balance.train import task_kwargs

TINY = dict(
    total_steps=512,
    batch=256,
    n_envs=4,
    eval_every=2,
    checkpoint_every=1,
    eval_trials=1,
    final_trials=1,
)


@pytest.mark.slow
def test_a_run_ships_policy_manifest_and_curve(tmp_path):
    manifest = BalanceTraining(BalanceConfig(**TINY), tmp_path, log=lambda s: None).run()
    saved = json.loads((tmp_path / "manifest.json").read_text())
    assert saved["steps"] == manifest["steps"] == 512
    for key in (
        "task",
        "config",
        "seed",
        "steps",
        "wall_time_s",
        "versions",
        "metrics",
        "algorithm",
    ):
        assert key in saved
    assert saved["versions"]["mujoco"] and saved["algorithm"] == "PPO"
    assert len(saved["metrics"]["region"]["max_force_N"]) == 8
    curve = json.loads((tmp_path / "curve.json").read_text())
    assert (tmp_path / "curve.png").is_file()
    assert [row["iteration"] for row in curve] == [1, 2]
    assert "region_area_N2" in curve[1] and "sampler_radii_N" in curve[0]
    assert zipfile.is_zipfile(tmp_path / "policy.zip")
    # The region's evaluation copies of the policy are not left behind.
    assert not [p for p in tmp_path.iterdir() if "eval_policy" in p.name]


@pytest.mark.slow
def test_stepping_problem_sets_its_own_pushes_and_protocol(tmp_path):
    config = BalanceConfig(problem="stepping", method="adaptive", **TINY)
    assert (config.pushes.magnitude_low, config.pushes.magnitude_high) == (60.0, 140.0)
    assert (config.adaptive.vertices, config.adaptive.initial) == (3, 60.0)
    assert config.w_d == 0.5 and config.net == [32, 32, 32]
    # What a config gives wins over the problem's defaults, field by field.
    custom = BalanceConfig(problem="stepping", adaptive={"k_low": 0.5}, w_d=0.2)
    assert custom.adaptive.k_low == 0.5 and custom.adaptive.vertices == 3 and custom.w_d == 0.2
    run = BalanceTraining(config, tmp_path, log=lambda s: None)
    assert np.degrees(run.sampler.directions).tolist() == pytest.approx([-45.0, 0.0, 45.0])
    manifest = run.run()
    assert manifest["task_kwargs"]["model_based"] == "stepping"
    region = manifest["metrics"]["region"]
    assert region["directions_deg"] == pytest.approx([-45.0, -22.5, 0.0, 22.5, 45.0])
    naive = BalanceConfig(problem="stepping", method="naive")
    assert task_kwargs(naive)["model_based"] == "none"


def test_a_config_file_and_the_problem_flag_merge_with_the_problems_defaults(tmp_path):
    from fallsafe.cli.train import _config

    path = tmp_path / "c.yaml"
    path.write_text("adaptive:\n  k_low: 0.5\npushes:\n  magnitude_high: 90\n")
    config = _config(BalanceConfig, path, {"problem": "stepping"})
    assert config.adaptive.k_low == 0.5 and config.adaptive.vertices == 3
    assert config.pushes.magnitude_high == 90 and config.pushes.magnitude_low == 60.0
    assert config.pushes.direction_high_deg == 45.0
    path.write_text("problem: [stepping]\n")  # a list where a name belongs: one line
    with pytest.raises(FallsafeError, match="problem"):
        _config(BalanceConfig, path, {})


@pytest.mark.slow
def test_resume_continues_from_the_checkpoint(tmp_path):
    BalanceTraining(BalanceConfig(**TINY), tmp_path, log=lambda s: None).run()
    with pytest.raises(FallsafeError, match="holds a checkpoint"):
        BalanceTraining(BalanceConfig(**TINY), tmp_path)
    other = BalanceConfig(**{**TINY, "seed": 5})
    with pytest.raises(FallsafeError, match="another config"):
        BalanceTraining(other, tmp_path, resume=True, log=lambda s: None).run()
    same = BalanceTraining(BalanceConfig(**TINY), tmp_path, resume=True, log=lambda s: None)
    manifest = same.run()  # already at its budget: resumes, trains nothing more
    assert manifest["steps"] == 512 and manifest["iterations"] == 2
    assert manifest["resumed_at_iterations"] == [2]
    longer = BalanceConfig(**{**TINY, "total_steps": 1024})  # extending the budget is fine
    manifest = BalanceTraining(longer, tmp_path, resume=True, log=lambda s: None).run()
    assert manifest["steps"] == 1024 and manifest["resumed_at_iterations"] == [2, 2]


@pytest.mark.slow
def test_resume_needs_a_checkpoint_and_survives_a_crash_mid_save(tmp_path):
    with pytest.raises(FallsafeError, match="holds no checkpoint"):
        BalanceTraining(BalanceConfig(**TINY), tmp_path / "none", resume=True)
    BalanceTraining(BalanceConfig(**TINY), tmp_path, log=lambda s: None).run()
    # A crash between the two renames of a save leaves only the previous checkpoint.
    (tmp_path / "checkpoint").rename(tmp_path / ".checkpoint.old")
    manifest = BalanceTraining(
        BalanceConfig(**TINY), tmp_path, resume=True, log=lambda s: None
    ).run()
    assert manifest["steps"] == 512 and (tmp_path / "checkpoint" / "model.zip").is_file()


@pytest.mark.slow
def test_a_corrupt_checkpoint_is_named(tmp_path):
    BalanceTraining(BalanceConfig(**TINY), tmp_path, log=lambda s: None).run()
    (tmp_path / "checkpoint" / "model.zip").write_bytes(b"not a zip")
    with pytest.raises(FallsafeError, match="model.zip does not load"):
        BalanceTraining(BalanceConfig(**TINY), tmp_path, resume=True).run()
    (tmp_path / "checkpoint" / "state.json").write_text("{half")
    with pytest.raises(FallsafeError, match="state.json. is corrupt"):
        BalanceTraining(BalanceConfig(**TINY), tmp_path, resume=True).run()


@pytest.mark.slow
def test_adaptive_sampler_state_is_checkpointed(tmp_path):
    run = BalanceTraining(BalanceConfig(**TINY), tmp_path, log=lambda s: None)
    run.run()
    state = json.loads((tmp_path / "checkpoint" / "state.json").read_text())
    assert state["sampler"]["radii"] == run.sampler.radii.tolist()
    assert np.all(np.asarray(state["sampler"]["radii"]) >= 1.0)


def test_cli_errors(tmp_path, capsys):
    for argv, match in [
        (["--problem", "walking"], "problem = 'walking'"),
        (["--method", "magic"], "method = 'magic'"),
        (["--steps", "0"], "total_steps = 0"),
    ]:
        with pytest.raises(SystemExit) as exit_info:
            main(["train", "balance", *argv, "--out", str(tmp_path / "r")])
        assert exit_info.value.code == 2
        assert match in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def _survival_time(policy_folder, seeds=range(6)) -> float:
    """Mean seconds the naive agent (PD tracking + residual) stays up, small pushes."""
    from fallsafe.learn.policy import load_policy
    from fallsafe.learn.push_sampling import UniformPushSampler
    from fallsafe.tasks.coman_balance import ComanBalance

    policy = load_policy(policy_folder)
    env = ComanBalance(model_based="none", push_sampler=UniformPushSampler(1.0, 2.0))
    times = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, _ = env.step(policy.act(obs))
            if terminated or truncated:
                break
        times.append(env.data.time)
    return float(np.mean(times))


@pytest.mark.slow
def test_tiny_training_learns_to_stand_where_pd_alone_falls(tmp_path):
    # PD tracking alone topples in about 1.6 s; 60k steps of PPO learn to stand the 3 s.
    config = BalanceConfig(
        method="naive",
        total_steps=61_440,
        batch=1024,
        n_envs=16,
        learning_rate=1e-3,
        eval_every=1000,
        checkpoint_every=1000,
        final_trials=1,
        pushes={"magnitude_low": 1.0, "magnitude_high": 2.0},
    )
    untrained = tmp_path / "untrained"
    BalanceTraining(
        config.model_copy(update={"total_steps": 1}), untrained, log=lambda s: None
    ).run()
    trained = tmp_path / "trained"
    BalanceTraining(config, trained, log=lambda s: None).run()
    before, after = _survival_time(untrained), _survival_time(trained)
    assert before < 2.0
    assert after > before + 0.5
