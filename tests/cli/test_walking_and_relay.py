import json

from fallsafe.cli import main


def test_human_walk_rejects_bad_settings(fails, tmp_path):
    fails(["train", "human-walk", "--steps", "0", "--out", str(tmp_path / "a")], "total_steps")
    config = tmp_path / "walk.yaml"
    config.write_text("gama: 0.9\n")
    fails(["train", "human-walk", "--config", str(config), "--out", str(tmp_path / "b")], "gama")
    fails(["train", "human-walk", "--resume", "--out", str(tmp_path / "c")], "no checkpoint")


def test_relay_rejects_bad_settings(fails, tmp_path):
    fails(["train", "relay", "--method", "nr", "--out", str(tmp_path / "a")], "sequence_from")
    fails(
        [
            "train",
            "relay",
            "--task",
            "fallsafe/HumanWalk-v0",
            "--steps-per-node",
            "512",
            "--out",
            str(tmp_path / "b"),
        ],
        "not a relay task",
    )
    fails(
        [
            "train",
            "relay",
            "--method",
            "one",
            "--sequence-from",
            str(tmp_path / "none"),
            "--steps-per-node",
            "512",
            "--out",
            str(tmp_path / "c"),
        ],
        "graph.json",
    )
    fails(["train", "relay", "--switch", "any", "--out", str(tmp_path / "d")], "switch")
    fails(["train", "relay", "--node-rounds", "0", "--out", str(tmp_path / "e")], "node_rounds")
    assert not any((tmp_path / f).exists() for f in "de")


def test_evaluate_gait_rejects_bad_input(fails, tmp_path):
    fails(["evaluate", "gait", "--policy", str(tmp_path / "missing.zip")], "no such file")
    fails(["evaluate", "gait", "--policy", str(tmp_path), "--seconds", "1"], "--seconds")
    junk = tmp_path / "junk.zip"
    junk.write_text("not a policy")
    fails(["evaluate", "gait", "--policy", str(junk), "--out", str(tmp_path / "o")], "not a policy")
    assert not (tmp_path / "o" / "gait.json").exists()


def test_human_walk_trains_and_resumes_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "run"
    config = tmp_path / "tiny.yaml"
    config.write_text(
        json.dumps(
            {
                "n_envs": 2,
                "n_steps": 64,
                "minibatch": 64,
                "epochs": 1,
                "checkpoint_every": 1,
                "threads": 1,
            }
        )
    )
    main(["train", "human-walk", "--config", str(config), "--steps", "128", "--out", str(out)])
    main(
        [
            "train",
            "human-walk",
            "--config",
            str(config),
            "--steps",
            "256",
            "--out",
            str(out),
            "--resume",
        ]
    )
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["steps"] == 256 and manifest["resumed_at_iterations"] == [1]
    assert (out / "tensorboard").is_dir()


def test_people_writes_the_fifteen_agents(tmp_path, capsys):
    out = tmp_path / "people.json"
    main(["people", "--seed", "2", "--out", str(out)])
    agents = json.loads(out.read_text())
    assert len(agents) == 15 and agents[0]["name"] == "train-00"
    assert "test-04" in capsys.readouterr().out
