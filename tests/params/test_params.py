import gymnasium as gym
import numpy as np
import pytest

from fallsafe import params
from fallsafe.errors import FallsafeError
from fallsafe.evaluate.region import default_controller
from fallsafe.params import ParameterSpace, Stage

# A value for each registered parameter, away from its default.
CHANGED = {
    "mass_scale": 1.3,
    "length_scale": 1.1,
    "joint_damping": 2.0,
    "torque_limit": 10.0,
    "pd_kp": 60.0,
    "pd_kd": 5.0,
    "ground_friction": 0.1,
    "sensor_delay": 0.04,
}


def _trajectory(values: dict[str, float]) -> np.ndarray:
    """Pelvis and joint states over 1 s under the standing controller, with a push."""
    from fallsafe.sim import Push

    env = gym.make("fallsafe/ComanStand-v0", params=values).unwrapped
    obs, _ = env.reset(seed=0, options={"pushes": [Push("torso", 0.5, 40.0, 0.2, 0.1)]})
    controller = default_controller(env)
    states = []
    for _ in range(100):
        obs, *_ = env.step(controller.act(obs))
        states.append(env.data.qpos.copy())
    return np.array(states)


def test_every_parameter_is_tested():
    assert set(CHANGED) == set(params.REGISTRY)


@pytest.mark.parametrize("name", sorted(CHANGED))
def test_each_parameter_changes_the_trajectory(name):
    nominal = _trajectory({})
    changed = _trajectory({name: CHANGED[name]})
    assert np.max(np.abs(changed - nominal)) > 1e-3, f"{name} had no effect"


def test_default_values_reproduce_the_nominal_trajectory():
    defaults = {n: p.default for n, p in params.REGISTRY.items()}
    np.testing.assert_allclose(_trajectory(defaults), _trajectory({}), atol=1e-9)


def test_setting_params_does_not_compound():
    env = gym.make("fallsafe/ComanStand-v0").unwrapped
    mass = env.total_mass
    env.reset(options={"params": {"mass_scale": 2.0}})
    env.reset(options={"params": {"mass_scale": 2.0}})
    assert env.model.body_subtreemass[0] == pytest.approx(2 * mass)
    assert env.total_mass == pytest.approx(2 * mass)
    env.reset(options={"params": {}})
    assert env.model.body_subtreemass[0] == pytest.approx(mass)


def test_space_ranges_sampling_and_normalised_view():
    space = ParameterSpace(
        train={"joint_damping": (0.3, 0.6), "mass_scale": (0.8, 1.2)},
        test={"joint_damping": (0.5, 0.8), "mass_scale": (1.1, 1.5)},
    )
    a = space.sample(np.random.default_rng(1), "test")
    b = space.sample(np.random.default_rng(1), "test")
    assert a == b
    assert 0.5 <= a["joint_damping"] <= 0.8 and 1.1 <= a["mass_scale"] <= 1.5
    np.testing.assert_allclose(
        space.normalise({"joint_damping": 0.6, "mass_scale": 0.8}), [1.0, -1.0]
    )
    x = space.normalise(a)
    assert space.denormalise(x) == pytest.approx(a)
    assert space.subset(observable=True) == ["mass_scale"]
    assert space.subset(observable=False) == ["joint_damping"]


def test_normalise_clips_values_beyond_the_training_ranges_to_their_edges():
    space = ParameterSpace(
        train={"joint_damping": (0.3, 0.6), "mass_scale": (0.8, 1.2)},
        test={"joint_damping": (0.5, 0.8), "mass_scale": (1.1, 1.5)},
    )
    beyond = {"joint_damping": 0.75, "mass_scale": 1.0}
    np.testing.assert_allclose(space.normalise(beyond), [2.0, 0.0])
    np.testing.assert_allclose(space.normalise(beyond, clip=True), [1.0, 0.0])
    np.testing.assert_allclose(space.normalise({"joint_damping": 0.0, "mass_scale": 1.1},
                                               clip=True), [-1.0, 0.5])  # fmt: skip


def test_stages():
    stages = params.split_by_stage({"length_scale": 1.1, "pd_kp": 50.0, "sensor_delay": 0.01})
    assert stages[Stage.BUILD] == {"length_scale": 1.1}
    assert stages[Stage.MODEL] == {"pd_kp": 50.0}
    assert stages[Stage.TASK] == {"sensor_delay": 0.01}


def test_bad_values_are_named():
    with pytest.raises(FallsafeError, match="'pd_kp' = -1"):
        gym.make("fallsafe/ComanStand-v0", params={"pd_kp": -1.0})
    with pytest.raises(FallsafeError, match="unknown parameter 'wingspan'"):
        params.get("wingspan")
    with pytest.raises(FallsafeError, match="low 0.6 is above high 0.3"):
        ParameterSpace(train={"joint_damping": (0.6, 0.3)})


@pytest.fixture
def temporary_parameters():
    """Register parameters for one test and remove them after it."""
    names = []

    def add(parameter):
        names.append(parameter.name)
        return params.register(parameter)

    yield add
    for name in names:
        params.REGISTRY.pop(name, None)


def test_named_bodies_and_joints(temporary_parameters):
    import mujoco

    from fallsafe.params import Parameter, Target, apply_to_model

    spec = mujoco.MjSpec()
    for i, name in enumerate(("a", "b")):
        body = spec.worldbody.add_body(name=name, pos=[i, 0, 0])
        body.add_joint(name=f"{name}_hinge", type=mujoco.mjtJoint.mjJNT_HINGE)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], mass=2.0)
    nominal = spec.compile()
    model = spec.compile()
    temporary_parameters(
        Parameter("test_a_mass", Target.BODY_MASS, 2.0, "kg", (0.1, 10.0), True, selector=("a",))
    )
    temporary_parameters(
        Parameter(
            "test_b_friction",
            Target.JOINT_FRICTION,
            0.0,
            "N m",
            (0.0, 5.0),
            False,
            selector=("b_hinge",),
        )
    )
    temporary_parameters(
        Parameter(
            "test_ghost_mass", Target.MASS_SCALE, 1.0, "x", (0.5, 2.0), True, selector=("ghost",)
        )
    )
    apply_to_model(model, nominal, {"test_a_mass": 5.0, "test_b_friction": 0.7})
    assert model.body("a").mass[0] == pytest.approx(5.0)
    assert model.body("b").mass[0] == pytest.approx(2.0)
    np.testing.assert_allclose(model.body("a").inertia, nominal.body("a").inertia * 2.5)
    assert model.body_subtreemass[0] == pytest.approx(7.0)
    assert model.dof_frictionloss.tolist() == [0.0, 0.7]
    with pytest.raises(FallsafeError, match="'ghost', which the model does not have"):
        apply_to_model(model, nominal, {"test_ghost_mass": 1.5})
