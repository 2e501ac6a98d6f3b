"""Zero-shot transfer tasks of the thesis's chapter 5 (Error-Aware Policy learning).

Gymnasium's MuJoCo Cartpole (`InvertedPendulum-v5`), `Hopper-v5` and `Walker2d-v5`, same
state, action and reward, whose dynamics parameters are set per episode: observable ones
(mu, which a policy may be given) and hidden ones (nu, which it may not). As in the
thesis's tables, every testing range, of mu and of nu, lies outside its training range.
Masses in kg, lengths in m (nominal values from gymnasium's XML); the walker's <side> is
right or left, each drawn on its own:

| task     | parameter             | mu/nu | nominal  | train          | test           |
|----------|-----------------------|-------|----------|----------------|----------------|
| Cartpole | pole_length (m)       | mu    | 0.6      | 0.3 - 0.9      | 0.95 - 1.2     |
|          | pole_mass (kg)        | mu    | 5.019    | 2.5 - 7.5      | 8.0 - 10.0     |
|          | cart_mass (kg)        | mu    | 10.47    | 5.0 - 15.0     | 16.0 - 20.0    |
|          | hinge_damping (N m s) | nu    | 1.0      | 0.5 - 1.5      | 0.0 - 0.3      |
|          | hinge_friction (N m)  | nu    | 0.0      | 0.1 - 0.3      | 0.0 - 0.05     |
|          | slider_friction (N)   | nu    | 0.0      | 0.0 - 5.0      | 10.0 - 20.0    |
| Hopper   | thigh_mass (kg)       | mu    | 4.058    | 2.0 - 6.0      | 6.5 - 8.0      |
|          | foot_mass (kg)        | mu    | 5.316    | 2.5 - 8.0      | 8.5 - 10.0     |
|          | shin_length (m)       | mu    | 0.5      | 0.35 - 0.65    | 0.7 - 0.8      |
|          | knee_damping (N m s)  | nu    | 1.0      | 0.5 - 1.5      | 2.0 - 3.0      |
|          | ankle_damping (N m s) | nu    | 1.0      | 0.5 - 1.5      | 2.0 - 3.0      |
|          | ground_friction_scale | nu    | 1.0      | 0.5 - 1.5      | 0.2 - 0.4      |
| Walker2d | <side>_thigh_mass (2) | mu    | 4.058    | 2.0 - 6.0      | 6.5 - 8.0      |
|          | <side>_foot_mass (2)  | mu    | 3.167    | 1.5 - 4.75     | 5.0 - 6.0      |
|          | torso_mass (kg)       | mu    | 3.665    | 1.8 - 5.5      | 6.0 - 7.5      |
|          | shin_length (m, both) | mu    | 0.5      | 0.35 - 0.65    | 0.7 - 0.8      |
|          | <side>_ankle_damping  | nu    | 0.1      | 0.05 - 1.0     | 1.5 - 3.0      |
|          | obs_delay (s)         | nu    | 0.0      | 0.0 - 0.02     | 0.03 - 0.05    |
|          | ground_friction_scale | nu    | 1.0      | 0.5 - 1.5      | 0.2 - 0.4      |

Walker2d's control step is 0.008 s, so the delay rounds to 0-2 steps in training and 4-6
in testing. `ground_friction_scale` multiplies every geom's sliding friction: MuJoCo takes
the larger coefficient of the two geoms in contact, so scaling all of them scales every
contact's (gymnasium gives feet 2.0 or 1.9, the floor 1.0 or 0.7) and 1.0 is gymnasium's.

Parameters appended to the observation are normalised so that their training range is
[-1, 1] and clipped to it (`clip_observed`): the universal policy, told the hidden values,
is told the nearest training value for a testing one.

These Parameters stay out of the global `fallsafe.params.REGISTRY`: their selectors name
bodies of gymnasium's models only, and the registry is for parameters any fallsafe body
understands (tests/params applies every registered default to a Coman).
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium import utils
from gymnasium.envs.mujoco.hopper_v5 import HopperEnv
from gymnasium.envs.mujoco.inverted_pendulum_v5 import InvertedPendulumEnv
from gymnasium.envs.mujoco.mujoco_env import expand_model_path
from gymnasium.envs.mujoco.mujoco_rendering import MujocoRenderer
from gymnasium.envs.mujoco.walker2d_v5 import Walker2dEnv
from gymnasium.spaces import Box

from fallsafe.params import Parameter, ParameterSpace, Stage, Target, apply_to_model


def _scale_shins(spec: mujoco.MjSpec, length: float, chains: Sequence[tuple[str, ...]]) -> None:
    """Lengthen each (shin body, knee joint, shin geom, foot body) chain to `length` m,
    the knee staying under the thigh, and raise the torso so the feet start as high."""
    change = 0.0
    for shin, knee, geom, foot in chains:
        half = spec.geom(geom).size[1]
        d = length / 2 - half  # every edit is nominal + delta, so the default is exact
        spec.geom(geom).size = spec.geom(geom).size + [0, d, 0]
        spec.joint(knee).pos = spec.joint(knee).pos + [0, 0, d]
        spec.body(shin).pos = spec.body(shin).pos - [0, 0, d]
        spec.body(foot).pos = spec.body(foot).pos - [0, 0, d]
        change = 2 * d
    spec.body("torso").pos = spec.body("torso").pos + [0, 0, change]
    # qpos of a slide joint is measured from its ref: keep qpos[1] the torso's height.
    spec.joint("rootz").ref += change


_POLE_LENGTH = 0.6  # m, the pole geom's fromto in gymnasium's XML


def _scale_pole(spec: mujoco.MjSpec, length: float) -> None:
    """Stretch the pole from its hinge; inertia follows from the geom when compiled."""
    geom = spec.geom("cpole")
    scale = length / _POLE_LENGTH
    geom.fromto = np.concatenate([geom.fromto[:3], geom.fromto[3:] * scale])


@cache
def _nominal_mass(xml: str, body: str) -> float:
    # The exact compiled figure, so the default mass leaves the model as gymnasium's.
    return float(mujoco.MjModel.from_xml_path(expand_model_path(xml)).body(body).mass[0])


def _mass(
    xml: str, name: str, bodies: tuple[str, ...], bounds: tuple[float, float] = (0.5, 20.0)
) -> Parameter:
    return Parameter(
        name, Target.BODY_MASS, _nominal_mass(xml, bodies[0]), "kg", bounds, True, "", bodies
    )


def _hidden(
    name: str,
    target: Target,
    default: float,
    unit: str,
    bounds: tuple[float, float],
    joints: Sequence[str] = (),
) -> Parameter:
    return Parameter(name, target, default, unit, bounds, False, "", tuple(joints))


class TransferEnv:
    """The parameter layer, mixed in before a gymnasium MuJoCo env.

    `set_params` applies at once: model-stage values (masses, damping, friction) change the
    running model in place; a geometry change compiles a new model and a fresh MjData, and
    the observation delay's buffer is refilled, so call `reset()` after it. Geometry is the
    only thing that rebuilds the model; stepping is gymnasium's own `step`.
    """

    #: (parameters, training ranges, testing ranges)
    definition: ClassVar[Callable[[], tuple[list[Parameter], dict, dict]]]
    #: edits gymnasium's spec for build-stage values
    edit_spec: ClassVar[Callable[[mujoco.MjSpec, Mapping[str, float]], None]]
    #: whether edit_spec changes gymnasium's model at the defaults too (it is then built
    #: through edit_spec from the start)
    edits_defaults: ClassVar[bool] = False

    def __init__(
        self,
        params: Mapping[str, float] | None = None,
        observe_params: bool = False,
        observe_hidden: bool = False,
        observed: Sequence[str] | None = None,
        clip_observed: bool = True,
        **kwargs: Any,
    ) -> None:
        """`observed` names the parameters appended to the observation, in that order,
        instead of the flags (an ablation that splits them into observed and not).
        `clip_observed`: an appended value beyond its training range is given as that
        range's edge (a network's inputs beyond what it learnt on are extrapolation);
        False appends it as it is."""
        super().__init__(**kwargs)
        # Pickle (and copy) with this class's arguments, not the parent's positional ones.
        utils.EzPickle.__init__(
            self,
            params=params,
            observe_params=observe_params,
            observe_hidden=observe_hidden,
            observed=observed,
            clip_observed=clip_observed,
            **kwargs,
        )
        self._clip_observed = clip_observed
        self.space = self.parameter_space()
        self._stage = {p.name: p.target.stage for p in self.space.parameters}
        self._observed = (self.space.subset(True) if observe_params else []) + (
            self.space.subset(False) if observe_hidden else []
        )
        if observed is not None:
            self._observed = [self.space.get(name).name for name in observed]
        base = self.observation_space.shape[0]
        self.observation_space = Box(-np.inf, np.inf, (base + len(self._observed),), np.float64)
        self._nominal = copy.deepcopy(self.model)
        self._build_values = (
            {} if self.edits_defaults else self._of_stage(self.space.defaults(), Stage.BUILD)
        )
        self._delay_steps = 0
        self._history: deque[np.ndarray] = deque()
        self.set_params(params or {})

    @classmethod
    def parameter_space(cls) -> ParameterSpace:
        """The task's parameters with their training and testing ranges."""
        parameters, train, test = cls.definition()
        return ParameterSpace(train, test, parameters=parameters)

    def _of_stage(self, values: Mapping[str, float], stage: Stage) -> dict[str, float]:
        return {n: v for n, v in values.items() if self._stage[n] is stage}

    def set_params(self, values: Mapping[str, float]) -> None:
        """Set dynamics parameters; unnamed ones return to gymnasium's values. They apply
        at once (see the class docstring): reset() before the next episode."""
        values = self.space.complete(values)
        build = self._of_stage(values, Stage.BUILD)
        if build != self._build_values:
            self._rebuild(build)
        model_values = self._of_stage(values, Stage.MODEL)
        apply_to_model(self.model, self._nominal, model_values, lookup=self.space.get)
        delay = self._of_stage(values, Stage.TASK).get("obs_delay", 0.0)
        self._delay_steps = int(round(delay / self.dt))
        self._history = deque(self._history, maxlen=self._delay_steps + 1)
        self._params = values
        self._param_obs = self.space.normalise(values, self._observed, self._clip_observed)

    def _rebuild(self, build: Mapping[str, float]) -> None:
        spec = mujoco.MjSpec.from_file(self.fullpath)
        self.edit_spec(spec, build)
        model = spec.compile()
        # As gymnasium's _initialize_simulation: the offscreen buffer fits the renderer.
        model.vis.global_.offwidth = self._nominal.vis.global_.offwidth
        model.vis.global_.offheight = self._nominal.vis.global_.offheight
        self.model, self._nominal = model, copy.deepcopy(model)
        self.data = mujoco.MjData(model)
        self.init_qpos = self.data.qpos.ravel().copy()
        self.init_qvel = self.data.qvel.ravel().copy()
        old = self.mujoco_renderer
        old.close()
        self.mujoco_renderer = MujocoRenderer(
            model,
            self.data,
            old.default_cam_config,
            old.width,
            old.height,
            old.max_geom,
            old.camera_id,
            None,
            old._vopt,
        )
        self._build_values = dict(build)

    @property
    def params(self) -> dict[str, float]:
        """Every parameter's current value."""
        return dict(self._params)

    def observable_vector(self) -> np.ndarray:
        """The observable parameters mu, normalised so the training range is [-1, 1]."""
        return self.space.normalise(self._params, self.space.subset(True))

    def hidden_vector(self) -> np.ndarray:
        """The hidden parameters nu, normalised alike."""
        return self.space.normalise(self._params, self.space.subset(False))

    def restore_state(self, qpos: np.ndarray, qvel: np.ndarray, time: float = 0.0) -> np.ndarray:
        """Put the simulation in (qpos, qvel) at `time`, as at the start of an episode (the
        delay buffer holds only this state's observation), and return the observation."""
        self.set_state(qpos, qvel)
        self.data.time = time
        obs = self._get_obs()
        self._history = deque([obs] * (self._delay_steps + 1), maxlen=self._delay_steps + 1)
        return self._observation(obs)

    def _observation(self, obs: np.ndarray) -> np.ndarray:
        if self._delay_steps:
            # The buffer holds the last k+1 observations; the oldest is k steps old.
            self._history.append(obs)
            obs = self._history[0].copy()  # the buffer's own array stays out of users' hands
        return np.concatenate((obs, self._param_obs)) if self._observed else obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Gymnasium's reset; `options={"params": {...}}` sets parameters first."""
        if options and "params" in options:
            self.set_params(options["params"])
        obs, info = super().reset(seed=seed, options=options)
        # Refill with the reset observation: nothing of the last episode is ever returned.
        self._history = deque([obs] * (self._delay_steps + 1), maxlen=self._delay_steps + 1)
        return self._observation(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = super().step(action)
        return self._observation(obs), reward, terminated, truncated, info


_PENDULUM = "inverted_pendulum.xml"
_HOPPER = "hopper.xml"
_WALKER = "walker2d_v5.xml"
_GROUND = _hidden("ground_friction_scale", Target.FRICTION_SCALE, 1.0, "x", (0.05, 3.0))
# Lengths take Target.LENGTH_SCALE for its build stage; their values are metres, which
# edit_spec turns into geometry.
_SHIN = Parameter("shin_length", Target.LENGTH_SCALE, 0.5, "m", (0.2, 1.0), True)


class Cartpole(TransferEnv, InvertedPendulumEnv):
    """Gymnasium's `InvertedPendulum-v5` (a cart on a slider with a hinged pole)."""

    @staticmethod
    def definition():
        parameters = [
            Parameter("pole_length", Target.LENGTH_SCALE, _POLE_LENGTH, "m", (0.1, 2.0), True),
            _mass(_PENDULUM, "pole_mass", ("pole",)),
            _mass(_PENDULUM, "cart_mass", ("cart",), bounds=(1.0, 40.0)),
            _hidden("hinge_damping", Target.JOINT_DAMPING, 1.0, "N m s/rad", (0, 10), ["hinge"]),
            _hidden("hinge_friction", Target.JOINT_FRICTION, 0.0, "N m", (0, 10), ["hinge"]),
            _hidden("slider_friction", Target.JOINT_FRICTION, 0.0, "N", (0, 100), ["slider"]),
        ]
        train = {
            "pole_length": (0.3, 0.9),
            "pole_mass": (2.5, 7.5),
            "cart_mass": (5.0, 15.0),
            "hinge_damping": (0.5, 1.5),
            "hinge_friction": (0.1, 0.3),
            "slider_friction": (0.0, 5.0),
        }
        # As in the thesis's tables, every testing range lies beyond training: longer,
        # heavier poles and heavier carts; damping and dry friction at the hinge steady the
        # pole, so testing has less of them (and a stickier cart), so that the unseen
        # systems are harder, not easier. Gymnasium's frictionless hinge (0) is a testing
        # value, not a training one.
        test = {"pole_length": (0.95, 1.2), "pole_mass": (8.0, 10.0), "cart_mass": (16.0, 20.0)}
        test |= {"hinge_damping": (0.0, 0.3), "hinge_friction": (0.0, 0.05)}
        test["slider_friction"] = (10.0, 20.0)
        return parameters, train, test

    @staticmethod
    def edit_spec(spec: mujoco.MjSpec, build: Mapping[str, float]) -> None:
        _scale_pole(spec, build["pole_length"])


class _HangingPendulum(InvertedPendulumEnv):
    """Gymnasium's cart-pole as a swing-up (`CartpoleSwingUp` says what changes)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.observation_space = Box(-np.inf, np.inf, (5,), np.float64)

    def _get_obs(self) -> np.ndarray:
        (x, theta), (xdot, thetadot) = self.data.qpos, self.data.qvel
        return np.array([x, np.cos(theta), np.sin(theta), xdot, thetadot])

    def reset_model(self) -> np.ndarray:
        noise = self._reset_noise_scale
        qpos = self.init_qpos + self.np_random.uniform(-noise, noise, self.model.nq)
        qpos[1] += np.pi
        qvel = self.init_qvel + self.np_random.uniform(-noise, noise, self.model.nv)
        self.set_state(qpos, qvel)
        return self._get_obs()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.do_simulation(action, self.frame_skip)
        obs = self._get_obs()
        x, spin = float(obs[0]), float(obs[4])
        effort = float(np.asarray(action).ravel()[0]) / 3.0
        steady = 0.5 * (1.0 + np.exp(-0.1 * spin * spin))
        reward = 0.5 * (1.0 + obs[1]) * (1.0 - 0.25 * x * x) * steady - 0.001 * effort**2
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), bool(not np.isfinite(obs).all()), False, {}


class CartpoleSwingUp(TransferEnv, _HangingPendulum):
    """Gymnasium's `InvertedPendulum-v5` as a swing-up, with the cart-pole's parameters
    and ranges. Unlike balancing, the best action depends on them: the energy a swing must
    reach and the force that catches the pole at the top follow from the pole's length
    and the masses.

    The pole starts hanging and its hinge turns freely. Observation: x, cos(theta),
    sin(theta), xdot, thetadot (theta 0 upright). Reward per step: (1 + cos theta) / 2
    (1 - x^2 / 4) (1 + exp(-thetadot^2 / 10)) / 2 - 0.001 (a / 3)^2, in [0, 1] but for
    the effort: 0.75 of it at the rail's ends (+-1 m), and about half for a pole that
    spins round (a swing-up's easy optimum). No fall ends an episode."""

    definition = staticmethod(Cartpole.definition)
    edits_defaults = True

    @staticmethod
    def edit_spec(spec: mujoco.MjSpec, build: Mapping[str, float]) -> None:
        _scale_pole(spec, build["pole_length"])
        spec.joint("hinge").limited = mujoco.mjtLimited.mjLIMITED_FALSE


class Hopper(TransferEnv, HopperEnv):
    """Gymnasium's `Hopper-v5`."""

    @staticmethod
    def definition():
        parameters = [
            _mass(_HOPPER, "thigh_mass", ("thigh",)),
            _mass(_HOPPER, "foot_mass", ("foot",)),
            _SHIN,
            _hidden("knee_damping", Target.JOINT_DAMPING, 1.0, "N m s/rad", (0, 20), ["leg_joint"]),
            _hidden(
                "ankle_damping", Target.JOINT_DAMPING, 1.0, "N m s/rad", (0, 20), ["foot_joint"]
            ),
            _GROUND,
        ]
        train = {
            "thigh_mass": (2.0, 6.0),
            "foot_mass": (2.5, 8.0),
            "shin_length": (0.35, 0.65),
            "knee_damping": (0.5, 1.5),
            "ankle_damping": (0.5, 1.5),
            "ground_friction_scale": (0.5, 1.5),
        }
        # every testing range beyond training, as in the thesis's tables: a heavier leg
        # with a longer shin, stiffer joints, a slipperier ground
        test = {"thigh_mass": (6.5, 8.0), "foot_mass": (8.5, 10.0), "shin_length": (0.7, 0.8)}
        test |= {"knee_damping": (2.0, 3.0), "ankle_damping": (2.0, 3.0)}
        test["ground_friction_scale"] = (0.2, 0.4)
        return parameters, train, test

    @staticmethod
    def edit_spec(spec: mujoco.MjSpec, build: Mapping[str, float]) -> None:
        _scale_shins(spec, build["shin_length"], [("leg", "leg_joint", "leg_geom", "foot")])


class Walker2d(TransferEnv, Walker2dEnv):
    """Gymnasium's `Walker2d-v5`. Each leg's thigh and foot masses and ankle damping are
    drawn on their own, as in the thesis (6 observable and 4 hidden numbers); one shin
    length serves both legs, so a walker's legs stay the same length."""

    @staticmethod
    def definition():
        parameters = [
            _mass(_WALKER, "right_thigh_mass", ("thigh",)),
            _mass(_WALKER, "left_thigh_mass", ("thigh_left",)),
            _mass(_WALKER, "right_foot_mass", ("foot",)),
            _mass(_WALKER, "left_foot_mass", ("foot_left",)),
            _mass(_WALKER, "torso_mass", ("torso",)),
            _SHIN,
        ]
        for side, joint in (("right", "foot_joint"), ("left", "foot_left_joint")):
            parameters.append(
                _hidden(f"{side}_ankle_damping", Target.JOINT_DAMPING, 0.1, "N m s/rad",
                        (0, 20), [joint])
            )  # fmt: skip
        parameters += [_hidden("obs_delay", Target.SENSOR_DELAY, 0.0, "s", (0.0, 0.2)), _GROUND]
        train = {"torso_mass": (1.8, 5.5), "shin_length": (0.35, 0.65)}
        for side in ("right", "left"):
            train |= {f"{side}_thigh_mass": (2.0, 6.0), f"{side}_foot_mass": (1.5, 4.75)}
            train[f"{side}_ankle_damping"] = (0.05, 1.0)
        train |= {"obs_delay": (0.0, 0.02), "ground_friction_scale": (0.5, 1.5)}
        # every testing range beyond training, as in the thesis's tables: heavier links, a
        # longer shin, stiffer ankles, a later sensing, a slipperier ground
        test = {"torso_mass": (6.0, 7.5), "shin_length": (0.7, 0.8)}
        for side in ("right", "left"):
            test |= {f"{side}_thigh_mass": (6.5, 8.0), f"{side}_foot_mass": (5.0, 6.0)}
            test[f"{side}_ankle_damping"] = (1.5, 3.0)
        test |= {"obs_delay": (0.03, 0.05), "ground_friction_scale": (0.2, 0.4)}
        return parameters, train, test

    @staticmethod
    def edit_spec(spec: mujoco.MjSpec, build: Mapping[str, float]) -> None:
        chains = [
            ("leg", "leg_joint", "leg_geom", "foot"),
            ("leg_left", "leg_left_joint", "leg_left_geom", "foot_left"),
        ]
        _scale_shins(spec, build["shin_length"], chains)
