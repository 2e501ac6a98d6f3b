import mujoco
import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.methods.sysid.fit import FitConfig, SearchSpace, fit
from fallsafe.methods.sysid.protocols import protocol_commands
from fallsafe.methods.sysid.recording import SETTLE_SECONDS, Recording
from fallsafe.methods.sysid.simulate import RobotModel, Simulator


@pytest.fixture(scope="module")
def robot():
    return RobotModel.quadruped()


def _recording(robot, values, protocols, seconds=1.0, rate=30.0, seed=0):
    samples = int(seconds * rate)
    commands = protocol_commands(np.random.default_rng(seed), robot.stand, protocols, samples, rate)
    blank = Recording(
        rate, tuple(protocols), robot.joint_names, commands, np.zeros((len(protocols), samples, 26))
    )
    with Simulator(robot) as simulator:
        states = simulator.simulate(blank, [values])[0]
    return Recording(rate, tuple(protocols), robot.joint_names, commands, states)


def test_a_replay_is_the_commands_held_step_by_step(robot):
    """The batched rollout gives what stepping the model by hand gives: settle, then each
    command held for its interval, a state taken at the interval's end."""
    rec = _recording(robot, {"kp": 70.0}, ["ground"], seconds=0.5, rate=25.0)
    model = robot.model("ground", {"kp": 70.0})
    data = mujoco.MjData(model)
    mujoco.mj_setState(
        model, data, robot.initial_state("ground"), mujoco.mjtState.mjSTATE_FULLPHYSICS
    )
    data.ctrl[:] = robot.stand
    mujoco.mj_step(model, data, int(round(SETTLE_SECONDS / model.opt.timestep)))
    qadr = [model.joint(j).qposadr[0] for j in robot.joint_names]
    vadr = [model.joint(j).dofadr[0] for j in robot.joint_names]
    for k in range(rec.samples):
        data.ctrl[:] = rec.commands[0, k]
        mujoco.mj_step(model, data, 20)  # 1/25 s at 500 Hz
        np.testing.assert_allclose(rec.states[0, k, :12], data.qpos[qadr], atol=1e-9)
        np.testing.assert_allclose(rec.states[0, k, 12:24], data.qvel[vadr], atol=1e-7)


def test_cma_es_recovers_a_servo_gain_and_a_mass(robot):
    truth = {"kp": 80.0, "thigh_mass": 1.3}
    rec = _recording(robot, truth, ["suspended", "suspended"], seconds=1.5)
    config = FitConfig(params=["kp", "thigh_mass"], generations=30, population=8, threads=1)
    result = fit(robot, rec, config, log=lambda *_: None)
    for name, value in truth.items():
        assert result["parameters"][name]["fitted"] == pytest.approx(value, rel=0.03)
    assert result["error"]["fitted"] < result["error"]["nominal"] / 100


def test_a_resumed_search_ends_where_an_uninterrupted_one_does(robot, tmp_path):
    rec = _recording(robot, {"kp": 75.0}, ["suspended"], seconds=0.5)
    config = FitConfig(params=["kp", "kd"], generations=4, population=4, threads=1)
    straight = fit(robot, rec, config, log=lambda *_: None)
    fit(robot, rec, config.model_copy(update={"generations": 2}), tmp_path, log=lambda *_: None)
    resumed = fit(robot, rec, config, tmp_path, resume=True, log=lambda *_: None)
    assert resumed["generations"] == 4
    assert resumed["parameters"] == straight["parameters"]
    with pytest.raises(FallsafeError, match="population"):
        fit(robot, rec, config.model_copy(update={"population": 6}), tmp_path, resume=True)
    (tmp_path / "search.pkl").write_bytes(b"garbage")
    with pytest.raises(FallsafeError, match="corrupt"):
        fit(robot, rec, config, tmp_path, resume=True)


def test_only_parameters_of_the_model_can_be_identified(robot):
    with pytest.raises(FallsafeError, match="unknown parameter 'wheel_mass'"):
        SearchSpace.around(robot, ["kp", "wheel_mass"], 3.0)
    with pytest.raises(FallsafeError, match="acts in the task"):
        SearchSpace.around(robot, ["sensor_delay"], 3.0)
    space = SearchSpace.around(robot, ["kp", "torso_mass"], 3.0)
    values = {"kp": 61.0, "torso_mass": 5.0}
    back = space.values(space.coordinates(values))
    assert back == pytest.approx(values)


def test_a_model_file_without_the_quadrupeds_bodies_is_refused(tmp_path):
    xml = tmp_path / "robot.xml"
    xml.write_text(
        "<mujoco><worldbody><geom name='floor' type='plane' size='1 1 .1'/>"
        "<body name='torso'><freejoint/><geom size='.1'/></body></worldbody></mujoco>"
    )
    with pytest.raises(FallsafeError, match="has no bodies .*FL_calf"):
        RobotModel.from_file(xml)
    (tmp_path / "broken.xml").write_text("<mujoco><worldbody>")
    with pytest.raises(FallsafeError, match="does not load"):
        RobotModel.from_file(tmp_path / "broken.xml")


def test_a_model_file_with_the_quadrupeds_names_replays_like_the_quadruped(robot, tmp_path):
    from fallsafe.bodies import quadruped

    xml = tmp_path / "quadruped.xml"
    xml.write_text(quadruped.build_spec().to_xml())
    from_file = RobotModel.from_file(xml)
    assert from_file.nominal["suspended"].nq == 12
    rec = _recording(robot, {"kp": 70.0}, ["suspended"], seconds=0.5)
    with Simulator(from_file) as simulator:
        states = simulator.simulate(rec, [{"kp": 70.0}])[0]
    np.testing.assert_allclose(states, rec.states, atol=1e-8)
