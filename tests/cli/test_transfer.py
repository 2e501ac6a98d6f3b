import json

import pytest

from fallsafe.cli import main


@pytest.mark.slow
def test_train_transfer_writes_a_policy_and_its_zero_shot_returns(tmp_path, capsys):
    out = tmp_path / "run"
    main(["train", "transfer", "--task", "cartpole", "--method", "dr", "--steps", "8192",
          "--out", str(out)])  # fmt: skip
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["task"] == "fallsafe/Cartpole-v0" and manifest["config"]["method"] == "dr"
    assert len(manifest["metrics"]["test_returns"]) == 20
    assert "unseen environments" in capsys.readouterr().out


def test_train_transfer_refuses_bad_input(fails, tmp_path):
    out = str(tmp_path / "r")
    fails(["train", "transfer", "--method", "magic", "--out", out], "method")
    fails(["train", "transfer", "--task", "ant", "--out", out], "task")
    fails(["train", "transfer", "--method", "eap", "--steps", "5000", "--out", out],
          "raise total_steps")  # fmt: skip
    fails(["train", "transfer", "--error", "half", "--out", out], "error")


def test_train_transfer_on_the_device_refuses_bad_input_before_drawing_people(fails, tmp_path):
    out = str(tmp_path / "r")
    base = ["train", "transfer", "--task", "assistive", "--out", out]
    fails([*base, "--set", 'observable=["shoe_size"]'], "unknown parameter 'shoe_size'")
    fails([*base, "--set", "n_validation_envs=0"], "n_validation_envs")
    fails([*base, "--method", "up", "--set", "test_envs=-1"], "test_envs")
    fails([*base, "--set", "reference=middle"], "Input should be 'centre'")
    assert not (tmp_path / "r").exists()  # nothing written
