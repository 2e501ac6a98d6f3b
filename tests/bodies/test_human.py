import mujoco
import numpy as np
import pytest

from fallsafe.bodies import human
from fallsafe.errors import FallsafeError


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return human.build()


def _site(model, data, name):
    return data.site_xpos[model.site(name).id].copy()


def _posed(model, **angles) -> mujoco.MjData:
    data = mujoco.MjData(model)
    for joint, angle in angles.items():
        data.qpos[model.joint(joint).qposadr[0]] = angle
    mujoco.mj_kinematics(model, data)
    return data


def test_degrees_of_freedom_and_servos(model):
    assert model.nv == 29 and len(human.JOINTS) == 23
    assert [model.actuator(i).name for i in range(model.nu)] == [f"{j}_servo" for j in human.JOINTS]
    assert np.all(model.jnt_actfrclimited[1:])


@pytest.mark.parametrize(
    "shape",
    [
        human.HumanShape(),
        human.HumanShape(45, 1.43, 0.70, 0.21),
        human.HumanShape(95, 1.97, 0.95, 0.26),
    ],
)
def test_dimensions_follow_the_four_figures(shape):
    model = human.build(human.HumanOptions(shape=shape))
    data = _posed(model)
    assert model.body_subtreemass[0] == pytest.approx(shape.mass)
    assert model.body("left_thigh").mass[0] == pytest.approx(0.100 * shape.mass)
    assert model.body("right_foot").mass[0] == pytest.approx(0.0145 * shape.mass)
    # Standing upright: soles on the floor, hips at ankle height + leg length, head at H.
    sole = _site(model, data, "left_heel")[2]
    assert sole == pytest.approx(0.0, abs=1e-9)
    hip = data.xpos[model.body("left_thigh").id][2]
    ankle = data.xpos[model.body("left_foot").id][2]
    assert hip - ankle == pytest.approx(shape.leg_length)
    head = model.geom("head")
    top = data.geom_xpos[head.id][2] + head.size[0]
    assert top == pytest.approx(shape.height)
    foot = _site(model, data, "left_toe")[0] - _site(model, data, "left_heel")[0]
    assert foot == pytest.approx(shape.foot_length - 0.03)  # sphere centres, 15 mm inside


def _stands(shape: human.HumanShape, seconds: float = 3.0) -> bool:
    """Stands under an ankle strategy: plantarflexion when the COM drifts ahead of a point
    2 cm in front of the ankles, dorsiflexion when behind."""
    model = human.build(human.HumanOptions(shape=shape))
    data = mujoco.MjData(model)
    ankles = [model.actuator(f"{s}_ankle_servo").id for s in human.SIDES]
    foot = model.body("left_foot").id
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
        lean = data.subtree_com[0][0] - data.xpos[foot][0] - 0.02
        data.ctrl[ankles] = np.clip(-3.0 * lean - 0.3 * data.qvel[0], -0.3, 0.3)
    return bool(data.qpos[2] > 0.99 * shape.hip_height)


@pytest.mark.parametrize("mass", [45.0, 95.0])
@pytest.mark.parametrize("height, leg", [(1.43, 0.70), (1.97, 0.95), (1.82, 0.88)])
@pytest.mark.parametrize("foot", [0.21, 0.26])
def test_every_extreme_of_the_thesis_ranges_builds_and_stands(mass, height, leg, foot):
    assert _stands(human.HumanShape(mass, height, leg, foot))


def test_joint_signs(model):
    """Flexion, dorsiflexion, adduction: the signs the reference gait is written in."""
    rest = _posed(model)

    def moved(site, **angles):
        return _site(model, _posed(model, **angles), site) - _site(model, rest, site)

    assert moved("left_knee_site", left_hip_flexion=0.5)[0] > 0.1  # knee forward
    assert moved("left_heel", left_knee=0.5)[0] < -0.05  # foot backward
    assert moved("left_toe", left_ankle=0.3)[2] > 0.02  # toes up
    assert moved("left_knee_site", left_hip_adduction=0.3)[1] < -0.05  # toward midline
    assert moved("right_knee_site", right_hip_adduction=0.3)[1] > 0.05
    assert moved("left_hand", left_shoulder_flexion=0.5)[0] > 0.1
    assert moved("left_hand", left_elbow=0.5)[0] > 0.05
    assert moved("right_hand", right_shoulder_adduction=-0.5)[1] < -0.1  # abducted outward


def test_invalid_figures_are_named():
    with pytest.raises(FallsafeError, match="height 2.5"):
        human.HumanShape(height=2.5)
    with pytest.raises(FallsafeError, match="leg_length"):
        human.HumanShape(height=1.40, leg_length=1.0)


def test_sampled_people_lie_in_their_ranges():
    rng = np.random.default_rng(0)
    for split, ranges in (("train", human.TRAIN_RANGES), ("test", human.TEST_RANGES)):
        for _ in range(200):
            shape = human.sample_shape(rng, split)
            for name, value in shape.items():
                lo, hi = ranges[name]
                assert lo <= value <= hi, (split, name, value)
            ratio = shape["leg_length"] / shape["height"]
            assert human.LEG_TO_HEIGHT[0] - 1e-9 <= ratio <= human.LEG_TO_HEIGHT[1] + 1e-9
            human.HumanShape(**shape)  # builds


def test_parameter_space_has_the_thesis_ranges():
    space = human.parameter_space()
    assert space.subset(observable=True) == list(human.OBSERVABLE)
    assert set(space.subset(observable=False)) == {
        "joint_damping",
        "torque_limit",
        "pd_kp",
        "pd_kd",
        "sensor_delay",
    }
    assert (space.train["pd_kp"].low, space.train["pd_kp"].high) == (500.0, 750.0)
    assert (space.test["sensor_delay"].low, space.test["sensor_delay"].high) == (0.045, 0.070)


def test_the_thesis_agents_lie_in_their_split_and_simulate():
    agents = human.thesis_agents(seed=1)
    assert [a["split"] for a in agents] == ["train"] * 10 + ["test"] * 5
    for agent in agents:
        ranges = human.TRAIN_RANGES if agent["split"] == "train" else human.TEST_RANGES
        assert set(agent["params"]) == set(ranges)
        for name, value in agent["params"].items():
            assert ranges[name][0] <= value <= ranges[name][1], (agent["name"], name)
    assert agents == human.thesis_agents(seed=1)
    from fallsafe.tasks.human_walk import HumanWalk

    env = HumanWalk(params=agents[-1]["params"])
    env.reset(seed=0)
    assert env.model.body_subtreemass[0] == pytest.approx(agents[-1]["params"]["mass"])
    assert env.sensor.delay == pytest.approx(agents[-1]["params"]["sensor_delay"])


def test_spread_shrinks_the_ranges_toward_the_default_body():
    rng = np.random.default_rng(0)
    default = human.HumanShape()
    assert human.sample_shape(rng, "train", spread=0.0) == pytest.approx(
        {
            "mass": default.mass,
            "height": default.height,
            "leg_length": default.leg_length,
            "foot_length": default.foot_length,
        }
    )
    narrow = [human.sample_shape(rng, "train", spread=0.2)["height"] for _ in range(200)]
    full = [human.sample_shape(rng, "train", spread=1.0)["height"] for _ in range(200)]
    assert np.ptp(narrow) < 0.25 * np.ptp(full)
    with pytest.raises(FallsafeError, match="spread"):
        human.sample_shape(rng, "train", spread=1.5)


def test_hidden_dynamics_draws_lie_in_their_ranges_and_widen_from_the_default():
    rng = np.random.default_rng(0)
    draws = [human.sample_dynamics(rng, "all") for _ in range(200)]
    assert set(draws[0]) == {"joint_damping", "torque_limit", "pd_kp", "pd_kd", "sensor_delay"}
    for name in draws[0]:
        low = min(human.TRAIN_RANGES[name][0], human.TEST_RANGES[name][0])
        high = max(human.TRAIN_RANGES[name][1], human.TEST_RANGES[name][1])
        values = [d[name] for d in draws]
        assert low <= min(values) and max(values) <= high
        train_low, train_high = human.TRAIN_RANGES[name]
        if (low, high) != (train_low, train_high):  # the span reaches past training's range
            assert max(values) > train_high or min(values) < train_low
    defaults = {p.name: p.default for p in human.PARAMETERS}
    assert human.sample_dynamics(rng, "train", spread=0.0) == {k: defaults[k] for k in draws[0]}


def test_a_walk_that_draws_dynamics_gives_each_episode_a_new_person():
    from fallsafe.tasks.human_walk import HumanWalk

    env = HumanWalk(dynamics_sampling="all", push_max=0.0)
    env.reset(seed=0)
    first = env.params
    env.reset()
    assert env.params["pd_kp"] != first["pd_kp"]
    assert env.sensor.delay == pytest.approx(env.params["sensor_delay"])
    assert env.params["height"] == first["height"]  # bodies are not drawn here
