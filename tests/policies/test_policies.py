import subprocess
import sys

import numpy as np
import pytest

from fallsafe import policies
from fallsafe.errors import FallsafeError
from fallsafe.evaluate.config import RegionConfig
from fallsafe.evaluate.region import make_agent, make_controller


def test_every_shipped_folder_is_listed_and_has_a_card():
    names = policies.names()
    assert {"balance/postural-adaptive", "relay/cartpole-auto", "falling/mixture"} <= set(names)
    for name in names:
        assert policies.summary(name).startswith(policies.card(name)["method"])


def test_load_returns_an_object_that_acts_for_each_kind():
    balance = policies.load("balance/postural-adaptive")
    task, kwargs = policies.task("balance/postural-adaptive")
    env = make_agent(RegionConfig(task=task, task_kwargs=kwargs))
    obs, _ = env.reset(seed=0)
    assert balance.act(obs).shape == env.action_space.shape
    relay = policies.load("relay/cartpole-auto")
    assert hasattr(relay, "reset") and hasattr(relay, "act")
    predictor = policies.load("assist/both-2d")
    predictor.reset()
    assert predictor.update(np.zeros(10)) in (True, False)


def test_a_shipped_name_as_controller_brings_its_task_and_arguments():
    config = RegionConfig(controller="balance/postural-adaptive", task_kwargs={"w_d": 0.3})
    task, kwargs = policies.task("balance/postural-adaptive")
    assert config.task == task
    assert config.task_kwargs == {**kwargs, "w_d": 0.3}  # the given argument wins
    # A task the user names is kept.
    assert RegionConfig(controller="balance/postural-adaptive", task="x/Y-v0").task == "x/Y-v0"
    env = make_agent(config)
    controller = make_controller(config.controller, env)
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(controller.act(obs)))


def test_names_that_are_not_shipped_or_cannot_act_are_refused():
    with pytest.raises(FallsafeError, match="no shipped policy 'balance/nope'; expected one of"):
        policies.card("balance/nope")
    with pytest.raises(FallsafeError, match="no shipped policy"):
        policies.shipped("../policies/balance/postural-adaptive")
    env = make_agent(RegionConfig())
    with pytest.raises(FallsafeError, match="does not act on a task's observation; expected"):
        make_controller("falling/mixture", env)


@pytest.mark.slow
def test_policies_list_and_show_commands():
    run = [sys.executable, "-m", "fallsafe"]
    listed = subprocess.run([*run, "policies", "list"], capture_output=True, text=True)
    assert listed.returncode == 0
    assert len(listed.stdout.splitlines()) == len(policies.names())
    shown = subprocess.run(
        [*run, "policies", "show", "balance/postural-adaptive"], capture_output=True, text=True
    )
    assert shown.returncode == 0 and "fallsafe/ComanBalance-v0" in shown.stdout
    assert "metrics.region.area_N2" in shown.stdout
    bad = subprocess.run([*run, "policies", "show", "nope"], capture_output=True, text=True)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_a_run_folder_as_controller_brings_its_manifests_task(tmp_path):
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(policies.shipped("balance/postural-uniform"), folder)
    config = RegionConfig(controller=str(folder))
    assert (config.task, config.task_kwargs) == policies.task("balance/postural-uniform")
    (folder / "manifest.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="manifest.json': expected a JSON object, not list"):
        RegionConfig(controller=str(folder))
    (folder / "manifest.json").write_text("{not json")
    with pytest.raises(ValueError, match="manifest.json' is corrupt"):
        RegionConfig(controller=str(folder))


def test_metric_rows_are_dotted_leaves_with_long_lists_counted():
    metrics = {
        "area_N2": 12345.678,
        "region": {"directions_deg": [0, 90], "max_force_N": [1.23456, 2.0]},
        "curve": list(range(20)),
        "name": "adaptive",
        "passed": True,
    }
    rows = dict(policies.metric_rows(metrics))
    assert rows == {
        "area_N2": "12346",
        "region.directions_deg": "[0, 90]",
        "region.max_force_N": "[1.235, 2]",
        "curve": "[20 values]",
        "name": "adaptive",
        "passed": "true",
    }
    kept = policies.metric_rows(metrics, skip=lambda key, value: key == "region")
    assert [key for key, _ in kept] == ["area_N2", "curve", "name", "passed"]
