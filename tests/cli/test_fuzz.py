"""Property-based fuzz of the command line: bad numbers never get past the parser."""

import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fallsafe.cli import main

BAD_FLOATS = ["nan", "inf", "-inf", "-5", "1e12", "-1e-9"]
BAD_BUDGETS = ["-1", "-7", "1e3", "nan", "1.5"]  # a huge budget is a long run, not a mistake
BAD_INTS = [*BAD_BUDGETS, "99999999999"]
POLICY = "src/fallsafe/policies/walking/human"

# (command, {option: kind}); every value drawn for an option is out of its domain.
COMMANDS = [
    (
        ["evaluate", "region"],
        {
            "--duration": "float",
            "--onset": "float",
            "--stay-up": "float",
            "--success-rate": "float",
            "--tolerance": "float",
            "--trials": "int",
            "--directions": "int",
            "--grid-points": "int",
            "--seed": "int",
            "--workers": "int",
            "--magnitude": "range",
            "--sector": "range",
        },
    ),
    (
        ["evaluate", "device", "--policy", "."],
        {
            "--swing": "float",
            "--max-force": "float",
            "--directions": "int",
            "--trials": "int",
            "--workers": "int",
            "--samples": "int",
            "--steps": "int",
        },
    ),
    (["evaluate", "falling"], {"--states": "int", "--seed": "int"}),
    (
        ["evaluate", "gait", "--policy", POLICY],
        {"--seconds": "float", "--seed": "int", "--bodies": "int", "--trials": "int"},
    ),
    (["demo", "balance"], {"--trials": "int", "--workers": "int"}),
    (["train", "fall-predictor"], {"--samples": "int", "--seed": "int", "--workers": "int"}),
    (["train", "recovery"], {"--steps": "budget", "--seed": "int"}),
    (
        ["train", "balance"],
        {"--steps": "budget", "--batch": "int", "--envs": "int", "--seed": "int"},
    ),
    (["train", "human-walk"], {"--steps": "budget", "--envs": "int", "--seed": "int"}),
    (["train", "falling"], {"--iterations": "budget", "--seed": "int"}),
    (["train", "transfer"], {"--steps": "budget", "--horizon": "int", "--seed": "int"}),
    (
        ["train", "relay"],
        {
            "--steps-per-node": "budget",
            "--node-rounds": "budget",
            "--max-nodes": "int",
            "--chains": "int",
            "--alpha": "float",
            "--seed": "int",
        },
    ),
    # Commands that write one file: the file's name follows the options.
    (
        ["record", "--policy", "balance/postural-naive"],
        {"--onset": "float", "--seconds": "float", "--seed": "int", "--push": "push"},
        "video.mp4",
    ),
    (["people"], {"--seed": "int", "--train": "int", "--test": "int"}, "people.json"),
    (
        ["trajectories"],
        {
            "--robot-seed": "int",
            "--suspended": "int",
            "--ground": "int",
            "--seconds": "float",
            "--rate": "float",
            "--seed": "int",
            "--threads": "int",
        },
        "recording.npz",
    ),
    (
        ["fit", "--data", "recording.npz"],
        {"--generations": "budget", "--population": "int", "--seed": "int", "--threads": "int"},
    ),
]
BAD_PUSHES = ["0:nan:0.1", "0:100:inf", "nan:1:1", "0:-5:0.1", "x", "0:1e12:0.1"]


@st.composite
def bad_call(draw):
    command, options, *written = draw(st.sampled_from(COMMANDS))
    name = draw(st.sampled_from(sorted(options)))
    kind = options[name]
    if kind == "float":
        value = draw(st.sampled_from(BAD_FLOATS))
    elif kind == "int":
        value = draw(st.sampled_from(BAD_INTS))
    elif kind == "budget":
        value = draw(st.sampled_from(BAD_BUDGETS))
    elif kind == "push":
        value = draw(st.sampled_from(BAD_PUSHES))
    else:
        low, high = draw(st.sampled_from([("0", "nan"), ("nan", "1"), ("5", "1"), ("0", "inf")]))
        value = f"{low}:{high}"
    return [*command, name, value], (written or ["run"])[0]


@settings(
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(case=bad_call())
def test_bad_numbers_end_in_one_line_and_exit_2(case, capsys, tmp_path_factory):
    call, written = case
    out = tmp_path_factory.mktemp("out") / written
    start = time.perf_counter()
    with pytest.raises(SystemExit) as exit_info:
        main([*call, "--out", str(out)])
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err.strip()
    assert exit_info.value.code == 2, (call, err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, (call, err)
    assert not out.exists(), call
    assert elapsed < 20.0, (call, elapsed)


# Commands with an output folder, with what they need to start (cheap settings).
OUT_COMMANDS = [
    ["evaluate", "region", "--trials", "1"],
    ["evaluate", "gait", "--policy", "src/fallsafe/policies/walking/human"],
    ["evaluate", "falling", "--states", "1"],
    ["demo"],
    ["train", "balance", "--steps", "64"],
    ["train", "falling", "--iterations", "1"],
    ["train", "transfer", "--steps", "1000"],
    ["train", "relay", "--steps-per-node", "256"],
    ["train", "human-walk", "--steps", "64"],
    ["train", "fall-predictor", "--samples", "100"],
    ["train", "recovery", "--steps", "64"],
    ["fit", "--data", "recording.npz"],
]
# A bad value for a string option, per command: (option, value).
BAD_STRINGS = [
    (["evaluate", "region"], "--task", "fallsafe/NoSuchTask-v0"),
    (["evaluate", "region"], "--controller", "balance/no-such-policy"),
    (["evaluate", "region"], "--fall", "wobble:3"),
    (["evaluate", "region"], "--mode", "sideways"),
    (["evaluate", "region"], "--directions-deg", "north"),
    (["evaluate", "region"], "--task-arg", "=3"),
    (
        ["evaluate", "region", "--model", "examples/statue.xml", "--fall", "tilt:45"],
        "--push-body",
        "nobody",
    ),
    (["evaluate", "falling"], "--policy", "README.md"),
    (["train", "balance"], "--problem", "sideways"),
    (["train", "balance"], "--method", "psychic"),
    (["train", "transfer"], "--task", "unicycle"),
    (["train", "transfer"], "--error", "half"),
    (["train", "relay"], "--task", "fallsafe/NoSuchTask-v0"),
    (["train", "relay"], "--method", "baton"),
    (["train", "fall-predictor"], "--sensors", "sonar"),
    (["train", "recovery"], "--device", "4d"),
    (["trajectories"], "--robot", "ghost"),
    (["fit", "--data", "recording.npz"], "--params", "kp,wheel_mass"),
    (["fit", "--data", "recording.npz"], "--params", "sensor_delay"),
    (["fit", "--data", "recording.npz"], "--model", "walrus"),
    (["fit", "--data", "README.md"], "--seed", "1"),
]


def _one_line_exit_2(argv, capsys, bound_s: float = 30.0) -> str:
    start = time.perf_counter()
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err.strip()
    assert exit_info.value.code == 2, (argv, err)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, (argv, err)
    assert elapsed < bound_s, (argv, elapsed)
    return err


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    command=st.sampled_from(OUT_COMMANDS),
    where=st.sampled_from(["file", "under_file"]),
)
def test_an_output_that_cannot_be_a_folder_is_refused_before_any_work(
    command, where, capsys, tmp_path_factory
):
    root = tmp_path_factory.mktemp("paths")
    blocker = root / "results.txt"
    blocker.write_text("keep me")
    out = blocker if where == "file" else blocker / "run"
    err = _one_line_exit_2([*command, "--out", str(out)], capsys)
    assert "results.txt" in err
    assert blocker.read_text() == "keep me"  # nothing already written is damaged
    assert sorted(p.name for p in root.iterdir()) == ["results.txt"]


@settings(
    max_examples=len(BAD_STRINGS),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(case=st.sampled_from(BAD_STRINGS))
def test_bad_strings_end_in_one_line_and_exit_2(case, capsys, tmp_path_factory):
    command, option, value = case
    out = tmp_path_factory.mktemp("out") / "run"
    _one_line_exit_2([*command, option, value, "--out", str(out)], capsys)
    assert not out.exists(), case
