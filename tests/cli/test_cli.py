import json
import subprocess
import sys
import zipfile

import pytest

from fallsafe.cli import main

QUICK = [
    "--directions",
    "3",
    "--trials",
    "1",
    "--tolerance",
    "20",
    "--stay-up",
    "1.0",
    "--workers",
    "1",
]


def test_region_writes_json_and_png(tmp_path, capsys):
    out = tmp_path / "r"
    main(["evaluate", "region", *QUICK, "--out", str(out)])
    data = json.loads((out / "region.json").read_text())
    assert len(data["max_force_N"]) == 3 and data["area_N2"] > 0
    assert (out / "region.png").stat().st_size > 1000
    assert "largest push survived" in capsys.readouterr().out


def test_task_args_reach_the_task(tmp_path):
    out = tmp_path / "r"
    main(
        [
            "evaluate",
            "region",
            *QUICK,
            "--controller",
            "zero",
            "--task-arg",
            "actuation=torque",
            "--out",
            str(out),
        ]
    )
    data = json.loads((out / "region.json").read_text())
    assert data["config"]["task_kwargs"] == {"actuation": "torque"}
    assert data["max_force_N"] == [0.0, 0.0, 0.0]  # no torque: falls without a push


def test_yaml_config_overridden_by_flags(tmp_path):
    cfg = tmp_path / "region.yaml"
    cfg.write_text("directions: 5\ntrials: 1\ntolerance: 20\nstay_up: 0.5\nduration: 0.1\n")
    out = tmp_path / "r"
    main(
        [
            "evaluate",
            "region",
            "--config",
            str(cfg),
            "--directions",
            "2",
            "--workers",
            "1",
            "--out",
            str(out),
        ]
    )
    data = json.loads((out / "region.json").read_text())
    assert data["directions_deg"] == [0.0, 180.0]
    assert data["config"]["duration"] == 0.1


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--push-body", "wing"], "push body 'wing' is not in the model"),
        (["--sector", "10:10"], "empty direction range"),
        (["--directions-deg", ","], "directions_deg: the list is empty"),
        (["--magnitude", "50:10"], "magnitude_min 50.0 must be below magnitude_max 10.0"),
        (["--magnitude", "fifty"], "expected LOW:HIGH"),
        (["--fall", "sink:1"], "fall criterion 'sink:1' not understood"),
        (["--trials", "0"], "trials = 0: Input should be greater than or equal to 1"),
        (["--mode", "random"], "mode = 'random'"),
        (["--directions", "many"], "Input should be a valid integer"),
        (["--task", "fallsafe/Nothing-v0"], "task 'fallsafe/Nothing-v0'"),
        (["--task-arg", "wings=2"], "unexpected keyword argument 'wings'"),
        (["--task-arg", "actuation"], "expected KEY=VALUE"),
    ],
)
def test_bad_arguments(fails, argv, match, tmp_path):
    out = tmp_path / "r"
    fails(["evaluate", "region", *QUICK, *argv, "--out", str(out)], match)
    assert not out.exists()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("wings: 2\n", "unknown key 'wings'; allowed keys: task, model"),
        ("directions: lots\n", "directions = 'lots': Input should be a valid integer"),
        ("success_rate: 1.5\n", "success_rate = 1.5: Input should be less than or equal to 1"),
        ("- a list\n", "expected a mapping"),
        ("directions: [\n", "is not valid YAML"),
    ],
)
def test_bad_config_files(fails, text, match, tmp_path):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    fails(["evaluate", "region", "--config", str(cfg), "--out", str(tmp_path / "r")], match)


def test_model_file_that_does_not_load(fails, tmp_path):
    bad = tmp_path / "robot.xml"
    bad.write_text("<mujoco><worldbody><body><geom type='blob'/></body></worldbody></mujoco>")
    for path, match in [
        (bad, "does not load as MJCF/URDF"),
        (tmp_path / "none.xml", "does not exist"),
    ]:
        argv = [
            "evaluate",
            "region",
            "--model",
            str(path),
            "--push-body",
            "b",
            "--fall",
            "tilt:b:45",
            "--out",
            str(tmp_path / "r"),
        ]
        fails(argv, match)


def test_controller_file_that_is_not_a_policy(fails, tmp_path):
    text = tmp_path / "policy.txt"
    text.write_text("not a policy")
    fails(
        ["evaluate", "region", *QUICK, "--controller", str(text)],
        "is not a policy: expected a Stable-Baselines3 .zip",
    )
    corrupt = tmp_path / "policy.zip"
    with zipfile.ZipFile(corrupt, "w") as z:
        z.writestr("data", "{truncated")
    fails(
        ["evaluate", "region", *QUICK, "--controller", str(corrupt)],
        "does not load as a policy",
    )


def test_policy_for_another_task_is_named(fails):
    from fallsafe.policies import shipped

    policy = str(shipped("balance/postural-adaptive"))
    # The folder's manifest names its task; a task given beside it wins, and is checked.
    fails(
        ["evaluate", "region", *QUICK, "--task", "fallsafe/ComanStand-v0", "--controller", policy],
        "takes observations of shape (29,), task 'fallsafe/ComanStand-v0' has (63,)",
    )


def test_config_that_is_not_text_or_gives_bad_task_kwargs(fails, tmp_path):
    binary = tmp_path / "policy.zip"
    binary.write_bytes(b"PK\x03\x04\xff\xfe\x00\x9c")
    fails(["evaluate", "region", "--config", str(binary)], "is not text")
    listed = tmp_path / "list.yaml"
    listed.write_text("task_kwargs: [1, 2]\n")
    fails(
        ["evaluate", "region", "--config", str(listed), "--task-arg", "a=1"],
        "task_kwargs = [1, 2]: expected a mapping",
    )


def test_failure_leaves_earlier_results_intact(fails, tmp_path):
    out = tmp_path / "r"
    main(["evaluate", "region", *QUICK, "--out", str(out)])
    before = (out / "region.json").read_bytes()
    fails(["evaluate", "region", *QUICK, "--magnitude", "9:1", "--out", str(out)], "magnitude")
    assert (out / "region.json").read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == ["region.json", "region.png"]


@pytest.mark.parametrize(
    "command",
    [[], ["demo"], ["evaluate"], ["evaluate", "region"], ["evaluate", "falling"], ["train"],
     ["train", "falling"]],
)  # fmt: skip
def test_help_says_what_and_shows_an_example(command, capsys):
    main([*command, "--help"])
    assert "Example" in capsys.readouterr().out


def test_installed_command_prints_no_traceback(tmp_path):
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "fallsafe",
            "evaluate",
            "region",
            "--magnitude",
            "5:1",
            "--out",
            str(tmp_path / "r"),
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert "Traceback" not in run.stderr and run.stderr.startswith("error: ")


@pytest.mark.parametrize(
    "problem, agents, directions",
    [
        ("postural", ["PD", "LQR", "LQR + residual"], 8),
        ("stepping", ["PD", "LQR", "LQR + stepping", "LQR + stepping + residual"], 5),
    ],
)
@pytest.mark.slow
def test_demo_balance_compares_pd_lqr_and_the_shipped_residual(
    problem, agents, directions, tmp_path, capsys
):
    argv = ["--problem", problem, "--trials", "1", "--workers", "2", "--out", str(tmp_path)]
    main(["demo", "balance", *argv])
    data = json.loads((tmp_path / "regions.json").read_text())
    assert list(data["regions"]) == agents
    for region in data["regions"].values():
        assert len(region["max_force_N"]) == directions and region["area_N2"] > 0
    assert (tmp_path / "regions.png").stat().st_size > 1000
    assert agents[-1] in capsys.readouterr().out
    assert data["policy"].endswith(f"{problem}-adaptive")


def test_demo_balance_names_an_unknown_problem(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["demo", "balance", "--problem", "walking", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "--problem 'walking'" in capsys.readouterr().err


def test_missing_shipped_policy_is_named():
    from fallsafe.errors import FallsafeError
    from fallsafe.policies import shipped

    with pytest.raises(FallsafeError, match="no shipped policy 'balance/nothing'"):
        shipped("balance/nothing")


def test_ctrl_c_exits_130_with_one_line(monkeypatch, capsys, tmp_path):
    """An interrupted command is not reported as a success."""
    import fallsafe.evaluate.region as region

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(region, "evaluate_region", interrupted)
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "region", "--directions", "2", "--out", str(tmp_path / "r")])
    assert exit_info.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("interrupted: fallsafe evaluate region")


@pytest.mark.slow
def test_ctrl_c_during_training_names_the_last_checkpoint(monkeypatch, capsys, tmp_path):
    import fallsafe.methods.falling.train as falling

    def save_then_interrupt(self, learner):
        real_save(self, learner)
        raise KeyboardInterrupt

    real_save = falling.FallingTraining.save
    monkeypatch.setattr(falling.FallingTraining, "save", save_then_interrupt)
    out = tmp_path / "run"
    argv = ["train", "falling", "--iterations", "2", "--config", str(tmp_path / "c.yaml")]
    (tmp_path / "c.yaml").write_text(
        "checkpoint_every: 1\ndp_tuples: 10\nteacher_updates: 5\neval_states: 2\n"
    )
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--out", str(out)])
    assert exit_info.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert f"its last checkpoint is in {out / 'checkpoint'} (continue with --resume)" in err[0]
    assert (out / "checkpoint").is_dir()


@pytest.mark.parametrize(
    "argv",
    [
        ["people", "--seed", "-1"],
        ["evaluate", "gait", "--policy", ".", "--seed", "-3"],
        ["evaluate", "gait", "--policy", ".", "--seconds", "nan"],
        ["evaluate", "falling", "--seed", "-2"],
        ["train", "balance", "--seed", "-1"],
        ["train", "human-walk", "--seed", "-1"],
        ["evaluate", "region", "--seed", "-1"],
    ],
)
def test_negative_seeds_and_nan_are_one_line_errors(fails, argv, tmp_path):
    fails([*argv, "--out", str(tmp_path / "o")] if argv[0] != "people" else argv, "")
    assert not (tmp_path / "o").exists()


def test_a_task_arg_that_is_not_yaml_is_one_line(fails, tmp_path):
    fails(["evaluate", "region", "--task-arg", "init_noise=[1,", "--out", str(tmp_path)], "YAML")


def test_a_garbage_binary_model_is_one_line_without_mujocos_warning(tmp_path, capfd):
    model = tmp_path / "robot.mjb"
    model.write_bytes(bytes(range(256)) * 2)
    argv = ["evaluate", "region", "--model", str(model), "--push-body", "torso"]
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--fall", "tilt:45", "--out", str(tmp_path / "r")])
    out, err = capfd.readouterr()  # file descriptors: MuJoCo's C code prints to them
    assert exit_info.value.code == 2
    assert "is not a MuJoCo binary model (.mjb)" in err and len(err.strip().splitlines()) == 1
    assert "WARNING" not in out + err


def test_set_reaches_every_setting_nested_ones_too_and_named_flags_win(tmp_path):
    from fallsafe.cli.train import _config
    from fallsafe.methods.balance.config import BalanceConfig

    path = tmp_path / "c.yaml"
    path.write_text("seed: 4\nnet: [8, 8]\n")
    sets = ["net=[16, 16]", "pushes.magnitude_high=60", "adaptive.k_low=0.7", "seed=5"]
    cfg = _config(BalanceConfig, path, {"seed": 6}, sets)
    assert cfg.net == [16, 16] and cfg.pushes.magnitude_high == 60.0
    assert cfg.adaptive.k_low == 0.7 and cfg.pushes.magnitude_low == 1.0  # the rest kept
    assert cfg.seed == 6  # file < --set < the named flag


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ("colour=red", "unknown key 'colour'; allowed keys: problem"),
        ("seed", "--set 'seed': expected KEY=VALUE"),
        ("seed.x=1", "seed = {'x': 1}: Input should be a valid integer"),
        ("total_steps=-5", "total_steps = -5"),
    ],
)
def test_bad_set_values_are_one_line(fails, tmp_path, value, match):
    fails(["train", "balance", "--set", value, "--out", str(tmp_path / "r")], match)
    assert not (tmp_path / "r").exists()


def test_ctrl_c_while_the_command_loads_exits_130_with_one_line(monkeypatch, capsys):
    """A Ctrl-C in the first second, while the command imports its modules, ends like a
    Ctrl-C later: one line, exit code 130, no traceback."""
    import builtins

    real_import = builtins.__import__

    def interrupted_import(name, *args, **kwargs):
        if name == "fallsafe.cli.app":
            raise KeyboardInterrupt
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted_import)
    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "region"])
    assert exit_info.value.code == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["interrupted: fallsafe evaluate region (while loading)"]


def test_train_flags_take_type_default_and_help_from_the_config_fields(capsys):
    """No option restated by hand: `--batch` is BalanceConfig.batch, described and
    defaulted as the field is; a bad value is the field's own one-line error."""
    from fallsafe.methods.balance.config import BalanceConfig

    field = BalanceConfig.model_fields["batch"]
    main(["train", "balance", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert " ".join(field.description.split()[:3]) in text
    assert f"(default: {field.default})" in text
    with pytest.raises(SystemExit) as exit_info:
        main(["train", "balance", "--batch", "0"])
    assert exit_info.value.code == 2
    assert "batch" in capsys.readouterr().err


def test_the_command_line_loads_without_pytorch():
    """The train commands read the methods' configs, never their trainers, to build."""
    code = "import sys, fallsafe.cli.app; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "False", out.stderr
