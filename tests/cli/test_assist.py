from fallsafe.cli import main


def test_fall_predictor_rejects_bad_settings(fails, tmp_path):
    fails(["train", "fall-predictor", "--sensors", "gps", "--out", str(tmp_path / "a")], "sensors")
    fails(["train", "fall-predictor", "--samples", "5", "--out", str(tmp_path / "b")], "samples")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    fails(["train", "fall-predictor", "--out", str(blocker)], "is a file")
    fails(["train", "fall-predictor", "--out", str(blocker / "under")], "under the file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_recovery_rejects_bad_settings(fails, tmp_path):
    fails(["train", "recovery", "--device", "4d", "--out", str(tmp_path / "a")], "actuation")
    fails(["train", "recovery", "--resume", "--out", str(tmp_path / "b")], "no checkpoint")
    config = tmp_path / "r.yaml"
    config.write_text("torque_limit: .nan\n")
    fails(["train", "recovery", "--config", str(config), "--out", str(tmp_path / "c")], "torque")


def test_evaluate_device_rejects_bad_input(fails, tmp_path):
    fails(["evaluate", "device", "--policy", str(tmp_path / "none")], "no such folder")
    fails(["evaluate", "device", "--policy", str(tmp_path), "--swing", "nan"], "--swing")
    fails(["evaluate", "device", "--policy", str(tmp_path), "--switch", "later"], "--switch")
    fails(
        ["evaluate", "device", "--policy", str(tmp_path), "--out", str(tmp_path / "o")],
        "manifest.json",
    )
    assert main is not None


def test_evaluate_device_refuses_bad_design_files(fails, tmp_path):
    design = tmp_path / "device.yaml"
    for text, match in (
        ("sensors: gps\n", "sensors"),
        ("torque_limit: .inf\n", "torque_limit"),
        ("mass: -1\n", "mass"),
        ("wings: 2\n", "unknown key 'wings'"),
        ("[1, 2]\n", "mapping"),
    ):
        design.write_text(text)
        err = fails(
            ["evaluate", "device", "--design", str(design), "--out", str(tmp_path / "o")], match
        )
        assert "device.yaml" in err
    fails(["evaluate", "device", "--out", str(tmp_path / "o")], "--policy")
    assert not (tmp_path / "o").exists()
