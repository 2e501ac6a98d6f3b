import json

import pytest
from pydantic import BaseModel, ConfigDict

from fallsafe.errors import FallsafeError
from fallsafe.learn.artifacts import MANIFEST_KEYS, require_same_config, write_manifest


class Settings(BaseModel):
    model_config = ConfigDict(extra="forbid")  # as fallsafe's configs

    total_steps: int = 100
    learning_rate: float = 3e-4
    net: tuple[int, int] = (64, 64)  # a tuple: saved JSON holds a list
    added_later: int = 7


def test_a_resume_may_extend_the_budget_and_fills_new_settings_with_defaults():
    saved = {"total_steps": 100, "learning_rate": 3e-4}  # written before added_later existed
    require_same_config("ckpt", saved, Settings(total_steps=500), "total_steps")


def test_a_resume_under_other_settings_names_what_differs():
    saved = Settings().model_dump()
    with pytest.raises(FallsafeError, match="another config .*learning_rate"):
        require_same_config("ckpt", saved, Settings(learning_rate=1e-3), "total_steps")
    with pytest.raises(FallsafeError, match="total_steps"):
        require_same_config("ckpt", saved, Settings(total_steps=5))  # no budget may change
    with pytest.raises(FallsafeError, match="removed_since"):
        require_same_config("ckpt", {**saved, "removed_since": 1}, Settings())


def test_a_resume_may_use_the_machine_otherwise():
    """Threads and processes change how a run uses the machine, not what it computes."""

    class Run(Settings):
        threads: int | None = None

    saved = Run(threads=1).model_dump()
    require_same_config("ckpt", saved, Run(threads=2), "total_steps", machine=["threads"])
    with pytest.raises(FallsafeError, match="threads"):
        require_same_config("ckpt", saved, Run(threads=2), "total_steps")


def test_a_resume_compares_saved_json_with_the_config_in_json_form():
    saved = json.loads(json.dumps(Settings().model_dump(mode="json")))  # as state.json holds it
    require_same_config("ckpt", saved, Settings())
    with pytest.raises(FallsafeError, match="net"):
        require_same_config("ckpt", saved, Settings(net=(32, 32)))


def test_a_checkpoint_without_a_config_is_refused():
    for saved in (None, {}):
        with pytest.raises(FallsafeError, match="records no config"):
            require_same_config("ckpt", saved, Settings(), "total_steps")


def test_a_manifest_holds_the_standard_keys_and_the_versions(tmp_path):
    full = dict.fromkeys(MANIFEST_KEYS, 1) | {"extra": 2}
    write_manifest(tmp_path, full)
    saved = json.loads((tmp_path / "manifest.json").read_text())
    assert saved["extra"] == 2 and "mujoco" in saved["versions"]
    with pytest.raises(ValueError, match="lacks seed, steps"):
        write_manifest(tmp_path / "b", {k: 1 for k in MANIFEST_KEYS if k not in ("seed", "steps")})
    assert not (tmp_path / "b").exists()


def test_a_manifest_names_the_commit_of_a_checkout(tmp_path):
    """Installed from a git checkout (as the README's install is), the versions name the
    commit the code came from, marked when src/ differs from it."""
    import subprocess
    from pathlib import Path

    import fallsafe

    root = Path(fallsafe.__file__).resolve().parents[2]
    if not (root / ".git").exists():
        pytest.skip("fallsafe is not installed from a git checkout")
    head = subprocess.run(
        ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    write_manifest(tmp_path, dict.fromkeys(MANIFEST_KEYS, 1))
    saved = json.loads((tmp_path / "manifest.json").read_text())
    assert saved["versions"]["fallsafe_commit"].split("+")[0] == head


def test_write_json_leaves_nothing_behind_when_it_fails(tmp_path):
    from fallsafe.files import write_json

    with pytest.raises(TypeError):
        write_json(tmp_path / "bad.json", {"x": object()})
    assert list(tmp_path.iterdir()) == []
    import os

    old = os.umask(0o022)
    try:
        write_json(tmp_path / "good.json", {"x": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "good.json").stat().st_mode & 0o777 == 0o644


def test_a_run_folder_in_use_by_another_process_is_refused(tmp_path):
    import subprocess
    import sys

    from fallsafe.learn.artifacts import run_checkpoint

    out = tmp_path / "run"
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time; from pathlib import Path;"
            "from fallsafe.learn.artifacts import run_checkpoint;"
            f"run_checkpoint(Path({str(out)!r}), False); print('held', flush=True);"
            "time.sleep(30)",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(FallsafeError, match="in use by another run"):
            run_checkpoint(out, False)
    finally:
        holder.kill()
        holder.wait()
    assert run_checkpoint(out, False) == out / "checkpoint"  # free once the holder ends
    assert run_checkpoint(out, False) == out / "checkpoint"  # and again in this process


def test_letting_go_removes_only_the_folders_a_refused_run_created(tmp_path):
    from fallsafe.learn.artifacts import held_run_folders, lock_run_folder, release_run_folders

    refused, written, existing = tmp_path / "refused", tmp_path / "written", tmp_path / "mine"
    existing.mkdir()
    for folder in (refused, written, existing):
        lock_run_folder(folder)
    (written / "manifest.json").write_text("{}")
    release_run_folders()
    assert not refused.exists()  # created, then nothing but its lock: gone
    assert (written / "manifest.json").is_file() and existing.is_dir()
    assert not set(held_run_folders()) & {refused, written, existing}
    lock_run_folder(written)  # free for the next run
    release_run_folders()


GOOD_MANIFEST = {
    "method": "balance",
    "task": "fallsafe/ComanBalance-v0",
    "config": {},
    "seed": 0,
    "steps": 10,
    "wall_time_s": 1.0,
    "metrics": {},
}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"steps": "many"}, "steps = 'many': Input should be a valid integer"),
        ({"steps": -3}, "steps = -3: Input should be greater than or equal to 0"),
        ({"metrics": [1]}, "metrics = [1]: Input should be a valid dictionary"),
        ({"method": None}, "method = None: Input should be a valid string"),
    ],
)
def test_a_misshapen_manifest_is_one_line_naming_the_field(tmp_path, change, message):
    from fallsafe.learn.artifacts import read_manifest

    (tmp_path / "manifest.json").write_text(json.dumps(GOOD_MANIFEST))
    assert read_manifest(tmp_path, "balance")["steps"] == 10
    with pytest.raises(FallsafeError, match="a balance run; expected a relay one"):
        read_manifest(tmp_path, "relay")
    (tmp_path / "manifest.json").write_text(json.dumps(GOOD_MANIFEST | change))
    with pytest.raises(FallsafeError) as err:
        read_manifest(tmp_path)
    assert message in str(err.value) and "\n" not in str(err.value)
    missing = {k: v for k, v in GOOD_MANIFEST.items() if k != "config"}
    (tmp_path / "manifest.json").write_text(json.dumps(missing))
    with pytest.raises(FallsafeError, match="config: Field required"):
        read_manifest(tmp_path)


def test_a_misshapen_checkpoint_state_is_refused_before_the_model_loads(tmp_path):
    from fallsafe.learn.artifacts import load_checkpoint

    folder = tmp_path / "checkpoint"
    folder.mkdir()
    (folder / "model.zip").write_bytes(b"not loaded: the state is checked first")
    state = {"config": {}, "curve": [], "wall_time_s": 5.0, "iteration": "three"}
    (folder / "state.json").write_text(json.dumps(state))
    with pytest.raises(FallsafeError, match="state.json': iteration = 'three'"):
        load_checkpoint(folder, object, None)
    (folder / "state.json").write_text(json.dumps({**state, "iteration": 3, "curve": {}}))
    with pytest.raises(FallsafeError, match="curve = {}: Input should be a valid list"):
        load_checkpoint(folder, object, None)


def test_a_manifest_names_the_code_each_part_of_a_resumed_run_ran_on(tmp_path, monkeypatch):
    import json

    from fallsafe.learn import run as run_module
    from fallsafe.methods.falling.config import FallingConfig
    from fallsafe.methods.falling.train import FallingTraining

    tiny = dict(
        updates_per_iteration=5, eval_every=2, checkpoint_every=2, dp_tuples=300,
        teacher_updates=20, eval_states=20,
        planner={"theta2_points": 7, "r2_points": 2, "dr_points": 2, "state_points": 21},
    )  # fmt: skip
    monkeypatch.setattr(run_module, "versions", lambda: {"fallsafe": "first"})
    FallingTraining(FallingConfig(iterations=2, **tiny), tmp_path, log=lambda _: None).run()
    assert json.loads((tmp_path / "manifest.json").read_text())["versions"] == {"fallsafe": "first"}
    monkeypatch.setattr(run_module, "versions", lambda: {"fallsafe": "second"})
    FallingTraining(FallingConfig(iterations=4, **tiny), tmp_path, resume=True,
                    log=lambda _: None).run()  # fmt: skip
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["versions"] == {"fallsafe": "first"}  # the code the run started on
    assert manifest["versions_at_each_start"] == [{"fallsafe": "first"}, {"fallsafe": "second"}]
