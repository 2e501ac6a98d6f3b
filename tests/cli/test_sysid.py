import json

import numpy as np
import pytest

from fallsafe.cli import main
from fallsafe.methods.sysid.recording import load_recording


def test_record_then_fit_writes_the_fit_and_its_convergence(tmp_path, capsys):
    rec = tmp_path / "rec.npz"
    main(["trajectories", "--suspended", "2", "--ground", "1", "--seconds", "1", "--out", str(rec)])
    recording = load_recording(rec)
    assert recording.protocol == ("suspended", "suspended", "ground")
    assert recording.states.shape == (3, 30, 26)
    out = tmp_path / "fit"
    argv = [
        "fit",
        "--data",
        str(rec),
        "--params",
        "kp,torso_mass",
        "--population",
        "4",
        "--threads",
        "1",
        "--out",
        str(out),
    ]
    main([*argv, "--generations", "2"])
    main([*argv, "--generations", "3", "--resume"])
    result = json.loads((out / "fit.json").read_text())
    assert result["generations"] == 3 and len(result["history"]) == 3
    assert set(result["parameters"]) == {"kp", "torso_mass"}
    assert result["error"]["fitted"] <= result["error"]["nominal"]
    assert (out / "convergence.png").stat().st_size > 1000
    assert "J " in capsys.readouterr().out


def test_fit_refuses_a_recording_of_other_joints(tmp_path, fails):
    rec = tmp_path / "rec.npz"
    main(
        ["trajectories", "--suspended", "1", "--ground", "0", "--seconds", "0.5", "--out", str(rec)]
    )
    with np.load(rec) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["joint_names"] = np.array([f"joint{i}" for i in range(12)])
    np.savez(tmp_path / "other.npz", **arrays)
    fails(
        ["fit", "--data", str(tmp_path / "other.npz"), "--out", str(tmp_path / "f")],
        "names the joints",
    )
    assert not (tmp_path / "f").exists()


@pytest.mark.parametrize(
    "argv, match",
    [
        (["trajectories", "--suspended", "0", "--ground", "0"], "not both 0"),
        (["trajectories", "--out", "rec.csv"], "expected a .npz file"),
        (["fit", "--data", "nowhere.npz"], "no such file"),
        (["fit", "--data", "x.npz", "--model", "robot.urdf"], "expected 'quadruped' or an MJCF"),
    ],
)
def test_bad_sysid_input_is_one_line(argv, match, fails, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fails(argv, match)
