import pickle
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fallsafe.tasks  # noqa: F401  registers the fallsafe/... ids
from fallsafe.errors import FallsafeError
from fallsafe.tasks.transfer import Cartpole, Hopper, Walker2d

# fallsafe id -> gymnasium's id of the same task
TASKS = {
    "fallsafe/Cartpole-v0": "InvertedPendulum-v5",
    "fallsafe/Hopper-v0": "Hopper-v5",
    "fallsafe/Walker2d-v0": "Walker2d-v5",
}
# The thesis's table (chapter 5): observable mu, hidden nu.
OBSERVABLE = {
    "fallsafe/Cartpole-v0": {"pole_length", "pole_mass", "cart_mass"},
    "fallsafe/Hopper-v0": {"thigh_mass", "foot_mass", "shin_length"},
    "fallsafe/Walker2d-v0": {"torso_mass", "shin_length"}
    | {f"{side}_{mass}_mass" for side in ("right", "left") for mass in ("thigh", "foot")},
}
HIDDEN = {
    "fallsafe/Cartpole-v0": {"hinge_damping", "hinge_friction", "slider_friction"},
    "fallsafe/Hopper-v0": {"knee_damping", "ankle_damping", "ground_friction_scale"},
    "fallsafe/Walker2d-v0": {"obs_delay", "ground_friction_scale"}
    | {f"{side}_ankle_damping" for side in ("right", "left")},
}
SPACES = {
    "fallsafe/Cartpole-v0": Cartpole.parameter_space(),
    "fallsafe/Hopper-v0": Hopper.parameter_space(),
    "fallsafe/Walker2d-v0": Walker2d.parameter_space(),
}
STEPS = 100


def _make(task, **kwargs):
    return gym.make(task, **kwargs).unwrapped


def _actions(env, n=STEPS):
    return np.random.default_rng(0).uniform(-1.0, 1.0, (n, *env.action_space.shape))


def _rollout(env, actions=None, seed=0):
    """Observations, rewards, terminations and physical states from a fixed seed and
    action sequence (stepping on past termination: the unwrapped env allows it)."""
    actions = _actions(env) if actions is None else actions
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "state": [env.state_vector()]}
    for a in actions:
        obs, reward, terminated, _, _ = env.step(a)
        out["obs"].append(obs)
        out["reward"].append(reward)
        out["terminated"].append(terminated)
        out["state"].append(env.state_vector())
    return {k: np.array(v) for k, v in out.items()}


def _assert_same(a, b):
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def _changed_value(space, name):
    """The end of the testing range farthest from the default."""
    p, r = space.get(name), space.test[name]
    return max((r.low, r.high), key=lambda v: abs(v - p.default))


CASES = [(task, name) for task in TASKS for name in SPACES[task].names]  # every parameter


@pytest.mark.parametrize("task", TASKS)
def test_parameters_are_the_thesis_table(task):
    space = SPACES[task]
    assert set(space.subset(observable=True)) == OBSERVABLE[task]
    assert set(space.subset(observable=False)) == HIDDEN[task]


@pytest.mark.parametrize("task", TASKS)
def test_defaults_reproduce_gymnasium_exactly(task):
    reference = _rollout(_make(TASKS[task]))
    env = _make(task)
    _assert_same(_rollout(env), reference)
    # Set explicitly, and back to the defaults after a geometry change (a rebuilt model).
    space = env.parameter_space()
    env.set_params(space.defaults())
    _assert_same(_rollout(env), reference)
    build = [p.name for p in space.parameters if p.target.stage == "build"]
    env.set_params(space.sample(np.random.default_rng(1), "test"))
    assert env.params[build[0]] != space.get(build[0]).default
    env.set_params({})
    _assert_same(_rollout(env), reference)


@pytest.fixture(scope="module")
def nominal_rollouts():
    return {task: _rollout(_make(task)) for task in TASKS}


@pytest.mark.parametrize("task,name", CASES)
def test_each_parameter_changes_the_trajectory(task, name, nominal_rollouts):
    space = SPACES[task]
    value = _changed_value(space, name)
    changed = _rollout(_make(task, params={name: value}))
    nominal = nominal_rollouts[task]
    # the delay changes what is observed, every other parameter the physics itself
    key = "obs" if name == "obs_delay" else "state"
    assert np.max(np.abs(changed[key] - nominal[key])) > 1e-3, f"{name}={value} had no effect"


@pytest.mark.parametrize("task", TASKS)
def test_testing_ranges_lie_outside_training_ranges(task):
    space = SPACES[task]
    for name in space.names:  # mu and nu alike, as in the thesis's tables
        train, test = space.train[name], space.test[name]
        assert test.high < train.low or test.low > train.high, name
    for name in space.names:
        if (task, name) == ("fallsafe/Cartpole-v0", "hinge_friction"):
            continue  # gymnasium's frictionless hinge is a testing value (see the task)
        p = space.get(name)
        assert space.train[name].low <= p.default <= space.train[name].high, name


def test_delay_steps_of_training_and_testing_do_not_overlap():
    env = _make("fallsafe/Walker2d-v0")
    space = env.parameter_space()
    steps = {}
    for split in ("train", "test"):
        r = getattr(space, split)["obs_delay"]
        steps[split] = {round(d / env.dt) for d in np.linspace(r.low, r.high, 101)}
    assert steps["train"] == {0, 1, 2} and steps["test"] == {4, 5, 6}


def test_pole_length_changes_the_pole():
    env = _make("fallsafe/Cartpole-v0")
    nominal = env.model.geom("cpole").size[1]
    env.set_params({"pole_length": 0.9})
    assert env.model.geom("cpole").size[1] == pytest.approx(1.5 * nominal)
    # the pole's centre of mass rises with it (mass held by pole_mass)
    assert env.model.body("pole").ipos[2] == pytest.approx(0.45, rel=1e-4)
    assert env.model.body("pole").mass[0] == pytest.approx(env.params["pole_mass"])


@pytest.mark.parametrize(
    "task,legs", [("fallsafe/Hopper-v0", [""]), ("fallsafe/Walker2d-v0", ["", "_left"])]
)
def test_shin_length_changes_the_legs(task, legs):
    def measure(env):
        mujoco.mj_forward(env.model, env.data)
        out = {}
        for leg in legs:
            knee = env.data.joint(f"leg{leg}_joint").xanchor
            ankle = env.data.joint(f"foot{leg}_joint").xanchor
            foot = env.data.geom(f"foot{leg}_geom").xpos[2]
            out[leg] = (
                np.linalg.norm(knee - ankle),
                foot,
                env.model.geom(f"leg{leg}_geom").size[1],
            )
        return out, env.data.qpos[1], env.data.body("torso").xpos[2]

    env = _make(task)
    nominal, z0, torso0 = measure(env)
    env.set_params({"shin_length": 0.65})
    changed, z1, torso1 = measure(env)
    for leg in legs:
        assert nominal[leg][0] == pytest.approx(0.5)
        assert changed[leg][0] == pytest.approx(0.65)
        assert changed[leg][2] == pytest.approx(0.325)
        assert changed[leg][1] == pytest.approx(nominal[leg][1])  # feet start as high
    # the torso is raised by the extra length, and qpos[1] still reads its height
    assert torso1 == pytest.approx(torso0 + 0.15) and z1 == pytest.approx(torso1)
    assert z0 == pytest.approx(torso0)
    assert env.init_qpos[1] == pytest.approx(torso1)


def test_each_walker_leg_has_its_own_masses_and_ankle_damping():
    env = _make("fallsafe/Walker2d-v0")
    nominal = env.model.body("thigh_left").mass[0], env.model.dof_damping.copy()
    env.set_params({"right_thigh_mass": 7.0, "right_ankle_damping": 2.0})
    assert env.model.body("thigh").mass[0] == pytest.approx(7.0)
    assert env.model.body("thigh_left").mass[0] == pytest.approx(nominal[0])
    right, left = (env.model.joint(j).dofadr[0] for j in ("foot_joint", "foot_left_joint"))
    assert env.model.dof_damping[right] == pytest.approx(2.0)
    assert env.model.dof_damping[left] == pytest.approx(nominal[1][left])


def test_observation_delay_returns_the_observation_from_k_steps_ago():
    k = 3
    plain = _make("fallsafe/Walker2d-v0")
    delayed = _make("fallsafe/Walker2d-v0", params={"obs_delay": k * plain.dt})
    actions = _actions(plain, 20)
    a, b = _rollout(plain, actions), _rollout(delayed, actions)
    np.testing.assert_array_equal(b["state"], a["state"])  # the physics is the same
    np.testing.assert_array_equal(b["obs"][k:], a["obs"][:-k])
    for t in range(k):  # before k steps have passed, the reset observation
        np.testing.assert_array_equal(b["obs"][t], a["obs"][0])
    # Each call returns an array of its own: changing one leaves the buffer as it was.
    first, _ = delayed.reset(seed=1)
    second = delayed.step(actions[0])[0]
    assert not np.shares_memory(first, second)
    first[:] = np.nan
    assert np.isfinite(delayed.step(actions[1])[0]).all()
    # Reset-safe: a new episode never returns the last one's observations.
    again = _rollout(delayed, actions, seed=5)
    fresh = _rollout(plain, actions, seed=5)
    np.testing.assert_array_equal(again["obs"][: k + 1], np.repeat(fresh["obs"][:1], k + 1, 0))


def test_bad_names_and_values_are_named():
    env = _make("fallsafe/Hopper-v0")
    with pytest.raises(FallsafeError, match=r"unknown parameter 'wingspan'; this task knows \["):
        env.set_params({"wingspan": 1.0})
    with pytest.raises(FallsafeError, match=r"'thigh_mass' = 100.0 kg: expected within \[0.5, 20"):
        env.set_params({"thigh_mass": 100.0})
    with pytest.raises(FallsafeError, match=r"'obs_delay' = -0.1 s: expected within \[0.0, 0.2\]"):
        gym.make("fallsafe/Walker2d-v0", params={"obs_delay": -0.1})
    with pytest.raises(FallsafeError, match="unknown parameter 'obs_delay'"):
        env.reset(options={"params": {"obs_delay": 0.01}})  # Hopper has no delay


def test_setting_params_does_not_compound_and_rebuilds_only_for_geometry():
    env = _make("fallsafe/Hopper-v0")
    model = env.model
    total = model.body_subtreemass[0]
    nominal_thigh = env.params["thigh_mass"]
    for _ in range(2):
        env.set_params({"thigh_mass": 6.0, "knee_damping": 2.0, "ground_friction_scale": 0.5})
    assert env.model is model  # masses, damping and friction are set in place
    assert model.body("thigh").mass[0] == pytest.approx(6.0)
    assert model.body_subtreemass[0] == pytest.approx(total + 6.0 - nominal_thigh)
    assert model.dof_damping[model.joint("leg_joint").dofadr[0]] == 2.0
    assert model.geom("foot_geom").friction[0] == pytest.approx(1.0)  # 2.0 x 0.5
    env.set_params({})
    assert model.body_subtreemass[0] == pytest.approx(total)
    env.set_params({"shin_length": 0.4})
    assert env.model is not model


def test_observe_params_appends_normalised_parameters():
    env = _make("fallsafe/Hopper-v0", observe_params=True, observe_hidden=True)
    values = {
        "thigh_mass": 6.0,
        "foot_mass": 2.5,
        "knee_damping": 1.0,
        "ground_friction_scale": 0.3,
    }
    obs, _ = env.reset(seed=0, options={"params": values})
    assert env.observation_space.shape == (11 + 6,) and env.observation_space.contains(obs)
    mu, nu = env.observable_vector(), env.hidden_vector()
    np.testing.assert_allclose(mu, [1.0, -1.0, 0.0])  # thigh, foot, shin (train range)
    np.testing.assert_allclose(nu, [0.0, 0.0, -1.4])
    np.testing.assert_array_equal(obs[11:], np.clip(np.concatenate([mu, nu]), -1.0, 1.0))
    plain = _make("fallsafe/Hopper-v0", params=values)
    np.testing.assert_array_equal(obs[:11], plain.reset(seed=0)[0])
    assert _make("fallsafe/Hopper-v0").observation_space.shape == (11,)


def test_observed_values_beyond_training_are_told_as_the_training_edge():
    # the universal policy's nu in a testing environment: friction far beyond training
    values = {"slider_friction": 15.0, "hinge_damping": 0.1, "pole_mass": 5.0}
    clipped = _make("fallsafe/Cartpole-v0", observe_params=True, observe_hidden=True)
    raw = _make("fallsafe/Cartpole-v0", observe_params=True, observe_hidden=True,
                clip_observed=False)  # fmt: skip
    told, _ = clipped.reset(seed=0, options={"params": values})
    as_is, _ = raw.reset(seed=0, options={"params": values})
    np.testing.assert_array_equal(told[:4], as_is[:4])  # the state is the same
    names = clipped.space.subset(True) + clipped.space.subset(False)
    slider, damping = names.index("slider_friction"), names.index("hinge_damping")
    assert as_is[4 + slider] == pytest.approx(5.0) and told[4 + slider] == 1.0
    assert as_is[4 + damping] == pytest.approx(-1.8) and told[4 + damping] == -1.0
    assert np.all(np.abs(told[4:]) <= 1.0)


def test_sampling_is_seeded_and_within_ranges():
    space = _make("fallsafe/Walker2d-v0").parameter_space()
    a = space.sample(np.random.default_rng(3), "test")
    assert a == space.sample(np.random.default_rng(3), "test")
    for name, value in a.items():
        assert space.test[name].low <= value <= space.test[name].high


def _check_env_warnings(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # No render check: without a display, glfw aborts the whole process.
        check_env(env.unwrapped, skip_render_check=True)
    return {str(w.message) for w in caught}


def test_make_and_check_env():
    env = gym.make("fallsafe/Hopper-v0")
    found = _check_env_warnings(env)
    # Only what gymnasium's own Hopper-v5 gets too: its Box is unbounded (-inf, inf).
    assert found == _check_env_warnings(gym.make("Hopper-v5"))
    assert all("infinity" in w for w in found)
    env.reset(seed=0)
    _, _, _, truncated, _ = env.step(env.action_space.sample())
    assert env.spec.max_episode_steps == 1000 and not truncated
    clone = pickle.loads(pickle.dumps(_make("fallsafe/Hopper-v0", params={"thigh_mass": 5.0})))
    assert clone.params["thigh_mass"] == 5.0


def test_the_swing_up_starts_hanging_and_its_pole_turns_over_the_top():
    env = _make("fallsafe/CartpoleSwingUpTransfer-v0", params={"pole_length": 0.9})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (5,) and obs[1] == pytest.approx(-1.0, abs=1e-3)  # cos theta: down
    assert not env.model.jnt_limited[env.model.joint("hinge").id]
    for t in range(200):  # pump: push one way, then the other
        force = 3.0 if (t // 10) % 2 == 0 else -3.0
        obs, reward, terminated, _, _ = env.step(np.array([force]))
        upright = 0.5 * (1 + obs[1]) * (1 - obs[0] ** 2 / 4) * (1 + np.exp(-(obs[4] ** 2) / 10)) / 2
        assert not terminated and reward == pytest.approx(upright - 0.001 * (force / 3) ** 2)
    assert abs(env.data.qpos[1]) > 2 * np.pi  # it went over the top, which balancing forbids
    # the rebuilt model of another pole keeps the hinge free, and the same parameters
    env.set_params({"pole_length": 0.4, "pole_mass": 3.0})
    assert not env.model.jnt_limited[env.model.joint("hinge").id]
    assert env.model.body("pole").mass[0] == pytest.approx(3.0)
    assert SPACES["fallsafe/Cartpole-v0"].train == env.parameter_space().train
