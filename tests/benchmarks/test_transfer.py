"""benchmarks/transfer.py's region cache: a region is reused only for the same settings and
the same policy files."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


@pytest.fixture
def transfer(import_benchmark):
    return import_benchmark("transfer")


class FakeRegion:
    """What evaluate_region returns, as far as the cache reads it."""

    def __init__(self, config, area: float) -> None:
        self.config, self.area = config, area

    def to_json(self) -> dict:
        return {"config": self.config.model_dump(mode="json"), "area_N2": self.area}


def test_a_cached_region_is_measured_again_for_a_retrained_policy(transfer, tmp_path, monkeypatch):
    import fallsafe.evaluate
    from fallsafe.evaluate import RegionConfig

    measured = []

    def evaluate_region(config):
        measured.append(config.controller)
        return FakeRegion(config, float(len(measured)))

    monkeypatch.setattr(fallsafe.evaluate, "evaluate_region", evaluate_region)
    policy = tmp_path / "run"
    policy.mkdir()
    (policy / "policy.zip").write_bytes(b"first policy")
    config = RegionConfig(task="fallsafe/AssistiveTransfer-v0", controller=str(policy))
    cache = tmp_path / "regions" / "run-person0.json"

    assert transfer.cached_region(config, cache)["area_N2"] == 1.0
    assert transfer.cached_region(config, cache)["area_N2"] == 1.0  # same policy: reused
    (policy / "policy.zip").write_bytes(b"retrained policy")
    assert transfer.cached_region(config, cache)["area_N2"] == 2.0
    (policy / "error_function.pt").write_bytes(b"an error function")
    assert transfer.cached_region(config, cache)["area_N2"] == 3.0
    assert len(measured) == 3


def test_a_built_in_controller_has_no_fingerprint(transfer):
    assert transfer.policy_fingerprint("zero") is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--task", "cartpole", "--push-study", "20"], "--push-study 20: expected --task"),
        (["--task", "assistive", "--push-study", "0"], "--push-study 0: expected --task assistive"),
        (["--seeds", "0"], "--seeds 0: expected at least 1"),
    ],
)
def test_bad_arguments_are_refused_by_name_before_anything_runs(
    transfer, monkeypatch, capsys, tmp_path, argv, message
):
    monkeypatch.setattr(sys, "argv", ["transfer.py", "--root", str(tmp_path), *argv])
    with pytest.raises(SystemExit):
        transfer.main()
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing trained or written


@pytest.mark.slow
def test_a_trial_run_writes_its_results_where_it_is_told_not_over_the_committed_ones(
    transfer, monkeypatch, tmp_path
):
    committed = {p: p.stat().st_mtime_ns for p in (BENCHMARKS / "results").glob("transfer_*")}
    settings = ["--set", "error_samples=20", "--set", "rounds=1", "--set", "test_envs=2"]
    monkeypatch.setattr(sys, "argv", [
        "transfer.py", "--task", "cartpole", "--seeds", "1", "--steps", "12288", "--jobs", "1",
        "--root", str(tmp_path / "runs"), "--results", str(tmp_path / "results"), *settings,
    ])  # fmt: skip
    transfer.main()
    written = sorted(p.name for p in (tmp_path / "results").iterdir())
    assert written == ["transfer_cartpole.json", "transfer_cartpole.png"]
    now = {p: p.stat().st_mtime_ns for p in (BENCHMARKS / "results").glob("transfer_*")}
    assert now == committed


def test_push_episodes_are_reused_only_for_the_same_job(transfer, tmp_path, monkeypatch):
    import fallsafe.evaluate.executor as executor

    person = {"mass": 70.0}
    job = ("zero", [], [person], 1, (300.0, 400.0))
    first = transfer.cached_episodes([job], tmp_path)
    assert len(first[0]) == 1 and set(first[0][0]) == {"return", "fell"}
    ran = []
    real = executor.run_jobs

    def counting(fn, jobs, workers=None):
        ran.extend(jobs)
        return real(fn, jobs, workers=workers)

    monkeypatch.setattr(executor, "run_jobs", counting)
    assert transfer.cached_episodes([job], tmp_path) == first and ran == []
    other_band = ("zero", [], [person], 1, (900.0, 1000.0))
    transfer.cached_episodes([job, other_band], tmp_path)
    assert ran == [other_band]


def test_the_critic_table_reads_each_runs_explained_variance_from_its_tensorboard(
    transfer, tmp_path
):
    from torch.utils.tensorboard import SummaryWriter

    run = tmp_path / "method-dr_seed-0"
    values = [0.0] * 35 + [0.5] * 25  # explains nothing for 35 iterations, then half
    writer = SummaryWriter(str(run / "tensorboard" / "PPO_1"))
    for step, value in enumerate(values):
        writer.add_scalar("train/explained_variance", value, step)
    writer.close()
    table = transfer.critic_explained_variance({"dr": [str(run)], "none": [str(tmp_path)]})
    assert list(table) == ["dr"]  # a folder without a TensorBoard has no row
    (row,) = table["dr"]
    assert row["updates"] == 60 and row["first_iteration_above"] == 36
    assert row["mean_early"] == 0.0 and row["mean_late"] == pytest.approx(0.5)


def test_a_policy_is_measured_on_the_device_it_was_trained_with(transfer):
    manifest = {"config": {"task_options": {"torque_limit": 90.0, "push_min": 400.0,
                                            "push_max": 1200.0}}}  # fmt: skip
    assert transfer.policy_device(manifest) == {"torque_limit": 90.0}
    assert transfer.policy_device({"config": {"task_options": None}}) == {}
    assert transfer.policy_device({"config": {}}) == {}


def test_a_finished_run_is_tested_again_clipped_and_unclipped_and_the_test_kept(
    transfer, tmp_path, monkeypatch
):
    import json
    import shutil

    import fallsafe.methods.transfer.train as train
    from fallsafe.methods.transfer.config import TransferConfig
    from fallsafe.policies import shipped

    run = tmp_path / "method-up_seed-0"
    shutil.copytree(shipped("transfer/cartpole-up"), run)
    manifest = json.loads((run / "manifest.json").read_text())
    metrics = transfer.cached_zero_shot(str(run), manifest, tmp_path / "zero-shot")
    # the universal policy is told hidden values beyond training: told the training edge it
    # holds the pole longer than told them as they are
    clipped, raw = metrics["test_returns"], metrics["unclipped"]["test_returns"]
    assert len(clipped) == len(raw) == len(manifest["environments"]["testing"])
    assert sum(clipped) > 2 * sum(raw)
    tested = []
    monkeypatch.setattr(train, "zero_shot_metrics", lambda *a: tested.append(a) or {})
    assert transfer.cached_zero_shot(str(run), manifest, tmp_path / "zero-shot") == metrics
    assert not tested  # the same policy files: the kept test
    fewer = transfer.testing_environments(TransferConfig(**manifest["config"]))[:2]
    monkeypatch.setattr(transfer, "testing_environments", lambda config: fewer)
    transfer.cached_zero_shot(str(run), manifest, tmp_path / "zero-shot")
    assert tested and tested[0][3] == fewer  # other testing environments: tested again


def test_every_method_and_ablation_gets_a_region_per_seed_and_person(
    transfer, tmp_path, monkeypatch
):
    import json

    import fallsafe.evaluate

    measured = []

    def evaluate_region(config):
        measured.append((config.controller, tuple(config.task_kwargs.get("observed", []))))
        return FakeRegion(config, 2.0 if config.controller == "zero" else 1.0)

    monkeypatch.setattr(fallsafe.evaluate, "evaluate_region", evaluate_region)
    folders = {}
    for key, observed in {"eap": ["mass"], "eap split0": ["height"]}.items():
        run = tmp_path / key.replace(" ", "-")
        run.mkdir()
        (run / "policy.zip").write_bytes(key.encode())
        (run / "manifest.json").write_text(json.dumps({"observed": observed, "config": {}}))
        folders[key] = [str(run)]
    people = [{"mass": 70.0}, {"mass": 80.0}]

    out = transfer.people_regions(folders, people, trials=1, cache=tmp_path / "regions")

    assert out["idle"]["mean_area_N2"] == 2.0
    for key in folders:
        assert out[key]["area_N2_per_seed_and_person"] == [[1.0, 1.0]]
        assert out[key]["over_idle"] == 0.5
    assert measured.count((folders["eap split0"][0], ("height",))) == 2  # its own inputs


def test_the_centre_ablation_trains_eap_with_its_reference_at_the_centre_on_its_seeds(transfer):
    runs = transfer.sweep_runs("assistive", seeds=4, ablations=["centre"], ablation_seeds=2)
    centre = [own for label, own in runs if label == "referencecentre"]
    assert centre == [{"method": "eap", "seed": s, "reference": "centre"} for s in (0, 1)]
    assert len(runs) == 3 * 4 + 2
