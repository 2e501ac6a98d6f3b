"""Does a walking policy walk like a person? The thesis's validation (4.3), measured.

From rollouts of a policy on fallsafe/HumanWalk-v0 (no training pushes, the gait clock
starting at the left heel strike):
1. hip and knee flexion over the gait cycle (from each left heel strike to the next,
   resampled to 51 points, averaged) against the reference and Winter's normative
   curves: correlation and RMS error per joint;
2. the left (stance) hip's torque-angle loop over one cycle;
3. foot placement after sagittal pushes against a linear model of foot placement in the
   COM state at mid-swing, fitted on unperturbed steps (after Wang and Srinivasan 2014);
4. speed, cadence and step length;
5. seconds walked without falling over 20 s, for the default body and sampled bodies;
6. the stability region of the human alone for 50 ms pelvis pushes at 30% of the left
   swing (the core evaluator with `onset_phase`).

A foot is on the ground when it touches the floor (its four sole spheres are its only
colliding geoms); a heel strike is a foot's first contact after at least 0.2 s in the air
(a swing: a foot that scuffs the floor near toe-off leaves it for less, and at 0.1 s such
scuffs counted as steps, which halved the step length and split cycles).

Besides the heel-strike cycles, the hip and knee curves are also averaged over the
policy's own gait clock (the phase it is given), with the phases at which the left foot
lands and lifts: an imitation policy can follow the reference's joint angles in time
(high correlation by clock) and still put its foot down late (lower correlation by heel
strike, as gait labs measure it). Beside them, where the reference's own joint angles put
the left foot down and up on this body with the pelvis upright (`reference_foot_phases`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from fallsafe.bodies import human
from fallsafe.bodies.gait import normative_curves
from fallsafe.errors import FallsafeError
from fallsafe.evaluate.config import RegionConfig
from fallsafe.sim.contact import floor_contacts
from fallsafe.sim.push import Push
from fallsafe.tasks import HUMAN_WALK
from fallsafe.tasks.human_walk import PUSH_DURATION, HumanWalk

SAMPLES = 51
CURVE_JOINTS = ("left_hip_flexion", "left_knee")
MIN_AIR = 0.2  # s in the air before a contact counts as a heel strike
# s on the floor after it: a swing foot's brief touchdown (one 20 ms step after a push)
# is no heel strike (a walk's stance lasts about 0.6 s)
MIN_STANCE = 0.1


@dataclass
class Walk:
    """One rollout, sampled at the control rate."""

    dt: float
    time: np.ndarray  # (T,)
    joints: np.ndarray  # (T, 23) rad
    left_hip_torque: np.ndarray  # (T,) N m, the servo's flexion torque
    contact: np.ndarray  # (T, 2) bool, left and right foot on the floor
    feet: np.ndarray  # (T, 2, 3) heel positions, m
    com: np.ndarray  # (T, 3)
    com_velocity: np.ndarray  # (T, 3)
    fall_time: float | None
    pushes: list[Push] = field(default_factory=list)
    phase: np.ndarray | None = None  # (T,) the policy's gait clock, in [0, 1)

    @property
    def seconds(self) -> float:
        """Seconds walked before falling (the whole rollout if it did not fall)."""
        return self.fall_time if self.fall_time is not None else float(self.time[-1])

    def heel_strikes(self, foot: int) -> np.ndarray:
        """Indices of the foot's heel strikes: touchdowns after `MIN_AIR` s in the air
        that stay on the floor for `MIN_STANCE` s (or until the record ends)."""
        on = self.contact[:, foot]
        stance = round(MIN_STANCE / self.dt)
        air = 0
        strikes = []
        for i, c in enumerate(on):
            if c and air * self.dt >= MIN_AIR and on[i : i + stance].all():
                strikes.append(i)
            air = 0 if c else air + 1
        return np.array(strikes, dtype=int)


def walk(
    env: HumanWalk, policy, seconds: float, seed: int = 0, pushes: list[Push] | None = None
) -> Walk:
    """Roll `policy` out on `env` for `seconds` (or until it falls)."""
    env.episode_seconds = max(env.episode_seconds, seconds + env.dt)
    obs, _ = env.reset(seed=seed, options={"pushes": pushes or []})
    m, d = env.model, env.data
    floor = m.geom_bodyid == 0
    feet = [m.body(f).id for f in human.FEET]  # left, right
    heels = [m.site(f"{s}_heel").id for s in human.SIDES]
    hip = m.joint("left_hip_flexion").dofadr[0]
    rows: dict[str, list] = {
        k: [] for k in ("t", "q", "tau", "contact", "feet", "com", "v", "phase")
    }
    for _ in range(int(np.ceil(seconds / env.dt)) + 1):  # bounded in steps as well as time
        if d.time >= seconds - 1e-9:
            break
        obs, _, fallen, _, _ = env.step(policy.act(obs))
        bodies = {body for body, _, _ in floor_contacts(m, d, floor)}
        touching = [foot in bodies for foot in feet]
        rows["t"].append(d.time)
        rows["q"].append(d.qpos[env.qadr].copy())
        rows["tau"].append(d.qfrc_actuator[hip])
        rows["contact"].append(touching)
        rows["feet"].append(d.site_xpos[heels].copy())
        rows["com"].append(d.subtree_com[0].copy())
        rows["v"].append(env.com_velocity())
        rows["phase"].append(env.phase)
        if fallen:
            break
    return Walk(
        env.dt,
        np.array(rows["t"]),
        np.array(rows["q"]),
        np.array(rows["tau"]),
        np.array(rows["contact"], dtype=bool),
        np.array(rows["feet"]),
        np.array(rows["com"]),
        np.array(rows["v"]),
        env.fall_time,
        list(pushes or []),
        np.array(rows["phase"]),
    )


def cycles(record: Walk, values: np.ndarray, skip: int = 1) -> np.ndarray:
    """`values` (T, k) over each left cycle (heel strike to heel strike), resampled to
    SAMPLES points: (cycles, SAMPLES, k). The first `skip` cycles are left out (the start
    from the reference state)."""
    strikes = record.heel_strikes(0)[skip:]
    out = []
    for a, b in zip(strikes[:-1], strikes[1:], strict=True):
        x = np.linspace(0.0, 1.0, b - a + 1)
        target = np.arange(SAMPLES) / SAMPLES
        out.append(
            np.stack(
                [np.interp(target, x, values[a : b + 1, j]) for j in range(values.shape[1])], 1
            )
        )
    return np.array(out)


def compare_curves(mean: np.ndarray, reference: np.ndarray) -> dict[str, float]:
    return {
        "correlation": float(np.corrcoef(mean, reference)[0, 1]),
        "rms_deg": float(np.degrees(np.sqrt(np.mean((mean - reference) ** 2)))),
    }


def joint_curves(record: Walk, env: HumanWalk) -> dict[str, Any]:
    """Mean hip and knee flexion over a cycle beside the reference and Winter's."""
    index = [human.JOINTS.index(j) for j in CURVE_JOINTS]
    per_cycle = cycles(record, record.joints[:, index])
    if len(per_cycle) == 0:
        raise FallsafeError(
            f"the policy walked {record.seconds:.1f} s without two left heel strikes after "
            "the first cycle: no gait cycle to compare"
        )
    mean = per_cycle.mean(axis=0)
    phases = np.arange(SAMPLES) / SAMPLES
    reference = env.gait.pose(phases, CURVE_JOINTS)
    normative = normative_curves().pose(phases, CURVE_JOINTS)
    out: dict[str, Any] = {"cycles": len(per_cycle), "curves": {}, "metrics": {}}
    for k, joint in enumerate(CURVE_JOINTS):
        out["curves"][joint] = {
            "policy_deg": np.degrees(mean[:, k]).tolist(),
            "policy_std_deg": np.degrees(per_cycle[:, :, k].std(axis=0)).tolist(),
            "reference_deg": np.degrees(reference[:, k]).tolist(),
            "normative_deg": np.degrees(normative[:, k]).tolist(),
        }
        out["metrics"][joint] = {
            "vs_reference": compare_curves(mean[:, k], reference[:, k]),
            "vs_normative": compare_curves(mean[:, k], normative[:, k]),
        }
    return out


def clock_curves(record: Walk, env: HumanWalk, skip_seconds: float = 1.0) -> dict[str, Any]:
    """Hip and knee flexion averaged over the policy's gait clock (51 phase bins) against
    the reference, and the clock phases at which the left foot lands and lifts."""
    if record.phase is None:
        raise FallsafeError("the walk holds no gait clock: record it with gait.walk")
    keep = np.flatnonzero(record.time >= skip_seconds)
    wraps = keep[1:][np.diff(record.phase[keep]) < 0]  # the clock's cycle starts
    index = [human.JOINTS.index(j) for j in CURVE_JOINTS]
    target = np.arange(SAMPLES) / SAMPLES
    per_cycle = [
        np.stack(
            [
                np.interp(target, record.phase[a:b], record.joints[a:b, j], period=1.0)
                for j in index
            ],
            axis=1,
        )
        for a, b in zip(wraps[:-1], wraps[1:], strict=True)
    ]
    if not per_cycle:
        raise FallsafeError("the walk holds no whole gait-clock cycle after its start")
    mean = np.mean(per_cycle, axis=0)
    reference = env.gait.pose(target, CURVE_JOINTS)
    metrics = {
        joint: compare_curves(mean[:, k], reference[:, k]) for k, joint in enumerate(CURVE_JOINTS)
    }
    strikes = record.heel_strikes(0)
    strikes = strikes[record.time[strikes] >= skip_seconds]
    lifts = np.flatnonzero(~record.contact[1:, 0] & record.contact[:-1, 0]) + 1
    lifts = lifts[record.time[lifts] >= skip_seconds]
    return {
        "metrics": metrics,
        "left_heel_strike_phase": _circular_mean(record.phase[strikes]),
        "left_lift_off_phase": _circular_mean(_lift_offs(record, lifts, strikes)),
        "reference": {"heel_strike_phase": 0.0, "lift_off_phase": float(env.gait.toe_off)},
        "reference_on_this_body": reference_foot_phases(env),
    }


def reference_foot_phases(
    env: HumanWalk, samples: int = 100, tolerance: float = 0.005
) -> dict[str, float | None]:
    """Where the reference's joint angles put the left foot down and up on this body: each
    phase's pose with the pelvis upright, the left foot down when its lowest sole point is
    within `tolerance` m of the lowest of both feet. The source cycle's heel strike is at
    phase 0 only with the pelvis motion (tilt, drop, rotation) that the reference leaves
    out."""
    m = env.model
    data = mujoco.MjData(m)
    points = {s: [m.site(f"{s}_heel").id, m.site(f"{s}_toe").id] for s in human.SIDES}
    phases = np.arange(samples) / samples
    down = np.zeros(samples, bool)
    for k, phase in enumerate(phases):
        data.qpos[:] = m.qpos0  # pelvis upright; only the feet's relative heights matter
        data.qpos[env.qadr] = np.clip(env.gait.pose(phase), *env.ranges.T)
        mujoco.mj_kinematics(m, data)
        left = data.site_xpos[points["left"], 2].min()
        lowest = min(left, data.site_xpos[points["right"], 2].min())
        down[k] = left - lowest < tolerance
    lands = np.flatnonzero(down & ~np.roll(down, 1))
    lifts = np.flatnonzero(~down & np.roll(down, 1))
    return {
        "heel_strike_phase": float(phases[lands[0]]) if len(lands) else None,
        "lift_off_phase": float(phases[lifts[0]]) if len(lifts) else None,
    }


def _lift_offs(record: Walk, lifts: np.ndarray, strikes: np.ndarray) -> np.ndarray:
    """The clock phase of each toe-off: the first lift after each heel strike (a scuff's
    later lift is not a toe-off)."""
    out = [record.phase[lifts[lifts > s][0]] for s in strikes if np.any(lifts > s)]
    return np.array(out)


def _circular_mean(phases: np.ndarray) -> float | None:
    if len(phases) == 0:
        return None
    angle = np.angle(np.mean(np.exp(2j * np.pi * np.asarray(phases))))
    return float((angle / (2 * np.pi)) % 1.0)


def torque_angle_loop(record: Walk) -> dict[str, list[float]]:
    """The left hip's flexion angle and servo torque over its mean cycle."""
    hip = human.JOINTS.index("left_hip_flexion")
    values = np.stack([record.joints[:, hip], record.left_hip_torque], axis=1)
    mean = cycles(record, values).mean(axis=0)
    return {"angle_deg": np.degrees(mean[:, 0]).tolist(), "torque_Nm": mean[:, 1].tolist()}


def spatiotemporal(record: Walk, skip_seconds: float = 2.0) -> dict[str, float]:
    """Speed, cadence and step length over the rollout after `skip_seconds`."""
    start = int(skip_seconds / record.dt)
    if len(record.time) <= start + 1:
        raise FallsafeError(f"the policy fell after {record.seconds:.1f} s: too short to measure")
    duration = record.time[-1] - record.time[start]
    speed = float((record.com[-1, 0] - record.com[start, 0]) / duration)
    steps = sum(int(np.sum(record.heel_strikes(f) >= start)) for f in (0, 1))
    cadence = 60.0 * steps / duration
    return {
        "speed_mps": speed,
        "cadence_steps_per_min": cadence,
        "step_length_m": speed * 60.0 / cadence if cadence > 0 else 0.0,
    }


def _steps(record: Walk, skip: int = 1) -> list[dict[str, float]]:
    """Every step: the COM state at mid-swing relative to the stance foot, and where the
    swing foot lands relative to it (forward, m)."""
    strikes = sorted((int(i), f) for f in (0, 1) for i in record.heel_strikes(f))[skip:]
    steps = []
    for (a, stance), (b, swing) in zip(strikes[:-1], strikes[1:], strict=True):
        if stance == swing:
            continue
        mid = (a + b) // 2
        origin = record.feet[mid, stance, 0]
        steps.append(
            {
                "index": b,
                "time": float(record.time[b]),
                "com": float(record.com[mid, 0] - origin),
                "com_velocity": float(record.com_velocity[mid, 0]),
                "placement": float(record.feet[b, swing, 0] - origin),
            }
        )
    return steps


def fit_foot_placement(steps: list[dict[str, float]]) -> np.ndarray:
    """Least squares placement = c0 + c1 com + c2 com_velocity."""
    if len(steps) < 4:
        raise FallsafeError(
            f"{len(steps)} unperturbed steps: need at least 4 to fit foot placement"
        )
    a = np.array([[1.0, s["com"], s["com_velocity"]] for s in steps])
    y = np.array([s["placement"] for s in steps])
    return np.linalg.lstsq(a, y, rcond=None)[0]


def predict_placement(coef: np.ndarray, step: dict[str, float]) -> float:
    return float(coef @ [1.0, step["com"], step["com_velocity"]])


def foot_placement(
    make_env, policy, unperturbed: Walk, magnitudes: list[float], seed: int = 0
) -> dict[str, Any]:
    """The linear model on unperturbed steps, and its error on the first two steps after
    a forward pelvis push (50 ms, at 30% of the left swing) of each magnitude."""
    steps = _steps(unperturbed)
    coef = fit_foot_placement(steps)
    residual = [s["placement"] - predict_placement(coef, s) for s in steps]
    out: dict[str, Any] = {
        "model": {"intercept_m": coef[0], "com_gain": coef[1], "com_velocity_gain_s": coef[2]},
        "unperturbed_steps": len(steps),
        "unperturbed_rms_error_cm": float(100 * np.sqrt(np.mean(np.square(residual)))),
        "pushes": [],
    }
    for magnitude in magnitudes:
        env = make_env()
        dt = env.model.opt.timestep
        onset = round(env.time_at_phase(env.gait.swing_phase(0.3), after=3.0) / dt) * dt
        push = Push(human.PELVIS, 0.0, float(magnitude), PUSH_DURATION, onset)
        record = walk(env, policy, onset + 3.0, seed=seed, pushes=[push])
        after = [s for s in _steps(record) if s["time"] > onset][:2]
        errors = [abs(s["placement"] - predict_placement(coef, s)) for s in after]
        out["pushes"].append(
            {
                "magnitude_N": float(magnitude),
                "impulse_Ns": float(magnitude * PUSH_DURATION),
                "fell": record.fall_time is not None,
                "steps_measured": len(errors),
                "error_cm": float(100 * np.mean(errors)) if errors else None,
                "placements_m": [s["placement"] for s in after],
                "predicted_m": [predict_placement(coef, s) for s in after],
            }
        )
    return out


def observation_options(policy: str) -> dict[str, Any]:
    """The task options a policy was trained with that shape its observation or its body,
    the person it walks among them (from the manifest beside it, if any)."""
    folder = Path(policy) if Path(policy).is_dir() else Path(policy).parent
    if not (folder / "manifest.json").is_file():
        return {}
    from fallsafe.learn.artifacts import read_manifest

    kwargs = read_manifest(folder).get("task_kwargs") or {}
    shaping = ("extended_observation", "straight", "joint_strength", "person")
    return {k: kwargs[k] for k in shaping if k in kwargs}


def region_config(
    policy: str, trials: int = 3, options: dict[str, Any] | None = None, directions: int = 8
) -> RegionConfig:
    """The human alone, 50 ms pelvis pushes at 30% of the left swing of the second cycle."""
    swing = HumanWalk(push_max=0.0, random_phase=False).gait.swing_phase(0.3)
    return RegionConfig(
        task=HUMAN_WALK,
        controller=policy,
        task_kwargs={
            "push_max": 0.0,
            "random_phase": False,
            "episode_seconds": 60.0,
            **(options or {}),
        },
        directions=directions,
        magnitude_min=0.0,
        magnitude_max=1500.0,
        duration=PUSH_DURATION,
        onset=1.5,
        onset_phase=swing,
        stay_up=3.0,
        trials=trials,
        tolerance=10.0,
    )


def evaluate_gait(
    policy: str,
    seconds: float = 20.0,
    bodies: int = 10,
    push_magnitudes: tuple[float, ...] = (100.0, 200.0, 300.0, 400.0),
    region: bool = True,
    region_trials: int = 3,
    seed: int = 0,
) -> dict[str, Any]:
    """Every measure of the module docstring for the policy at `policy` (gait.json's)."""
    from fallsafe.evaluate.region import evaluate_region, make_controller

    options = observation_options(policy)

    def make_env(params: dict[str, float] | None = None) -> HumanWalk:
        return HumanWalk(params=params, push_max=0.0, random_phase=False, init_noise=0.0, **options)

    env = make_env()
    controller = make_controller(policy, env)
    model = getattr(controller, "model", None)
    if model is not None and model.observation_space.shape != env.observation_space.shape:
        raise FallsafeError(
            f"policy '{policy}' takes observations of shape {model.observation_space.shape}; "
            f"{HUMAN_WALK} gives {env.observation_space.shape}"
        )
    record = walk(env, controller, seconds, seed=seed)
    out: dict[str, Any] = {"policy": policy, "seconds": seconds, "seed": seed}
    survival = [{"body": "default", "seconds": record.seconds}]
    for k, figures in enumerate(human.sample_people(bodies, seed=seed)):
        other = walk(make_env(figures), controller, seconds, seed=seed + k + 1)
        survival.append({"body": figures, "seconds": other.seconds})
    out["survival"] = {
        "rollout_s": seconds,
        "bodies": survival,
        "all_walked_full": all(s["seconds"] >= seconds - env.dt for s in survival),
    }
    if record.fall_time is not None and record.seconds < 6.0:
        out["error"] = f"the default body fell after {record.seconds:.1f} s; no gait to measure"
        return out
    gait = joint_curves(record, env)
    out["curves"] = gait["curves"]
    out["curve_metrics"] = gait["metrics"]
    out["cycles"] = gait["cycles"]
    out["by_gait_clock"] = clock_curves(record, env)
    out["torque_angle_loop_left_hip"] = torque_angle_loop(record)
    out["spatiotemporal"] = spatiotemporal(record)
    out["reference_spatiotemporal"] = {
        "speed_mps": env.gait.speed,
        "cadence_steps_per_min": 120.0 / env.gait.period,
        "step_length_m": env.gait.stride_length / 2,
    }
    out["foot_placement"] = foot_placement(
        make_env, controller, record, list(push_magnitudes), seed
    )
    if region:
        out["region"] = evaluate_region(region_config(policy, region_trials, options)).to_json()
    return out
