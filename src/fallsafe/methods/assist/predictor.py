"""The fall predictor (thesis 4.3): an RBF support-vector machine on the device's sensors.

Data: walking rollouts of the person wearing the device, switched off
(`fallsafe/AssistedWalk-v0`, the human policy walking), each pushed once, 50 ms on the
pelvis, with a random magnitude (uniform in [0, `push_max`] N), direction (uniform over
360 deg) and onset (a random gait phase in the second or third cycle). The human policy
is followed for `horizon` s after the push; the rollout is labelled 'falls' if the
human falls within it (HumanWalk's fall: pelvis low or tilted past 60 deg), else
'recovers'. Samples are the device's sensor readings (`AssistedWalk`'s observation for
the design: IMU and/or hip encoders, delayed) at `per_rollout` steps drawn from the
`window` s that start `window_start` s after the push's onset (and end before the fall),
each with its rollout's label; `unpushed_fraction` more come from the steps before the
push, labelled 'recovers', so that ordinary walking is seen too. The window starts 0.2 s
late because the sensors are 40 ms late and the body takes a moment to show the push:
on readings from the push's first 50 ms the predictor was right 58% of the time, from
0.25-0.45 s 85-89%. A sample's features are the reading at its step and the readings
`history_step` steps (0.1 s) and twice that before it (`history` readings in all), so
that the predictor sees how the readings move.

Model: `StandardScaler` then `SVC(kernel='rbf')` in one scikit-learn `Pipeline`, C and
gamma chosen by cross-validated grid search on a subset, then scored by 6-fold
cross-validation on all samples and fitted on all of them. Saved with skops (no pickle:
a file from someone else cannot run code on load) beside a JSON card of its design and
metrics.
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fallsafe.bodies import human
from fallsafe.errors import FallsafeError
from fallsafe.methods.assist.config import DEFAULT_CONFIRM, PredictorConfig
from fallsafe.sim.push import Push

FALLS, RECOVERS = 1, 0
PUSH_DURATION = 0.05  # s
MODEL_FILE = "predictor.skops"
CARD_FILE = "predictor.json"


@dataclass
class Rollouts:
    """Device readings of pushed walks: `features[i]` is rollout i's per-step readings from
    reset to its end, `times[i]` their times; `onset`, `fall_time` (nan if none) and
    `magnitude`, `direction_deg` per rollout."""

    features: list[np.ndarray]
    times: list[np.ndarray]
    onset: np.ndarray
    fall_time: np.ndarray
    magnitude: np.ndarray
    direction_deg: np.ndarray

    @property
    def falls(self) -> np.ndarray:
        return np.isfinite(self.fall_time)


def _make_env(config: PredictorConfig, params: dict[str, float] | None = None):
    from fallsafe.tasks.assisted_walk import AssistedWalk

    return AssistedWalk(
        human_policy=config.human_policy,
        actuation=config.actuation,
        sensors=config.sensors,
        sensor_delay=config.sensor_delay,
        switch="off",
        params=params,
        push_max=0.0,
        episode_seconds=60.0,
        random_phase=False,
    )


def _rollout_job(job: tuple[dict[str, Any], int, int, bool]) -> list[dict[str, Any]]:
    """In a worker: `count` pushed walks from rollout index `first` on."""
    data, first, count, test_bodies = job
    config = PredictorConfig(**data)
    env = _make_env(config)
    out = []
    for index in range(first, first + count):
        rng = np.random.default_rng([config.seed, index, int(test_bodies)])
        params = None
        if test_bodies:
            params = human.sample_shape(rng, "test")
        elif config.bodies == "train":
            params = human.sample_shape(rng, "train")
        out.append(push_walk(env, config, rng, params))
    return out


def push_walk(env, config: PredictorConfig, rng: np.random.Generator, params) -> dict[str, Any]:
    """One walk pushed once at a random phase of its second or third cycle; the device's
    readings at every step until `horizon` s after the push or a fall."""
    obs, _ = env.reset(
        seed=int(rng.integers(2**31)), options={"params": params or {}, "pushes": []}
    )
    dt = env.model.opt.timestep
    onset = env.time_at_phase(float(rng.uniform()), after=1.5)
    onset = round(onset / dt) * dt
    push = Push(
        human.PELVIS,
        float(np.radians(rng.uniform(0.0, 360.0))),
        float(rng.uniform(0.0, config.push_max)),
        PUSH_DURATION,
        onset,
    )
    env.set_pushes([push])
    features, times = [obs], [env.data.time]
    zero = np.zeros(env.action_space.shape)
    fall_time = np.nan
    end = onset + PUSH_DURATION + config.horizon
    for _ in range(int(np.ceil(end / env.dt)) + 1):
        obs, _, fallen, _, _ = env.step(zero)
        features.append(obs)
        times.append(env.data.time)
        if fallen:
            fall_time = float(env.data.time)
            break
        if env.data.time >= end - 1e-9:
            break
    return {
        "features": np.array(features, dtype=np.float32),
        "times": np.array(times),
        "onset": onset,
        "fall_time": fall_time,
        "magnitude": push.magnitude,
        "direction_deg": float(np.degrees(push.direction)),
    }


def collect_rollouts(
    config: PredictorConfig, count: int, test_bodies: bool = False, log=print
) -> Rollouts:
    """`count` pushed walks, over `workers` processes; the same seed gives the same walks
    with any number of workers."""
    from fallsafe.cores import default_workers
    from fallsafe.evaluate.executor import run_jobs

    workers = config.workers or default_workers()
    chunk = max(1, min(50, -(-count // (4 * workers))))
    jobs = [
        (config.model_dump(), first, min(chunk, count - first), test_bodies)
        for first in range(0, count, chunk)
    ]
    walks: list[dict[str, Any]] = []
    start = time.perf_counter()
    for part in run_jobs(_rollout_job, jobs, workers):
        walks += part
        log(f"rollouts {len(walks)}/{count} ({time.perf_counter() - start:.0f} s)")
    return Rollouts(
        features=[w["features"] for w in walks],
        times=[w["times"] for w in walks],
        onset=np.array([w["onset"] for w in walks]),
        fall_time=np.array([w["fall_time"] for w in walks]),
        magnitude=np.array([w["magnitude"] for w in walks]),
        direction_deg=np.array([w["direction_deg"] for w in walks]),
    )


def confirmed(positive: np.ndarray, confirm: int) -> np.ndarray:
    """True where `positive` holds at this step and the `confirm - 1` before it."""
    run = np.zeros(len(positive), dtype=int)
    for i, value in enumerate(np.asarray(positive, dtype=bool)):
        run[i] = (run[i - 1] + 1 if i else 1) if value else 0
    return run >= confirm


def stack_history(features: np.ndarray, history: int, step: int) -> np.ndarray:
    """Each row beside the rows `step`, 2 `step`, ... before it (`history` in all; before
    the first row, the first row), as one feature vector: (T, k) -> (T, history k)."""
    index = np.arange(len(features))
    return np.concatenate(
        [features[np.maximum(index - j * step, 0)] for j in range(history)], axis=1
    )


def label_samples(
    rollouts: Rollouts,
    config: PredictorConfig,
    rng: np.random.Generator,
    features: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(features, labels, rollout index) of the samples drawn from `rollouts`: after the
    push, `per_rollout` steps from the window (before any fall) with the rollout's label;
    before it, `unpushed_fraction` of the samples labelled 'recovers'. `features` maps a
    walk's readings (T, k) to its per-step samples (default: `stack_history` as the
    config says)."""
    x, y, which = [], [], []
    pushed = config.per_rollout
    unpushed = int(round(pushed * config.unpushed_fraction / (1 - config.unpushed_fraction)))
    for i, (readings, times) in enumerate(zip(rollouts.features, rollouts.times, strict=True)):
        if features is None:
            feats = stack_history(readings, config.history, config.history_step)
        else:
            feats = features(readings)
        onset, fall = rollouts.onset[i], rollouts.fall_time[i]
        start = onset + config.window_start
        end = min(start + config.window, fall if np.isfinite(fall) else np.inf)
        after = np.flatnonzero((times >= start - 1e-9) & (times < end - 1e-9))
        before = np.flatnonzero((times >= 0.5) & (times < onset - 1e-9))
        label = FALLS if np.isfinite(fall) else RECOVERS
        if len(after):
            pick = rng.choice(after, min(pushed, len(after)), replace=False)
            x.append(feats[pick])
            y += [label] * len(pick)
            which += [i] * len(pick)
        if unpushed and len(before):
            pick = rng.choice(before, min(unpushed, len(before)), replace=False)
            x.append(feats[pick])
            y += [RECOVERS] * len(pick)
            which += [i] * len(pick)
    return np.concatenate(x), np.array(y), np.array(which)


def rollouts_needed(config: PredictorConfig) -> int:
    per = config.per_rollout / (1 - config.unpushed_fraction)
    return int(np.ceil(config.samples / per))


class FallPredictor:
    """A fitted predictor. Online, `reset()` at a walk's start and `update(reading)` at
    every step (it keeps the readings its features stack); offline, `predict` on stacked
    features (`stack_history`).

    One sample is classified from the fitted SVM's own arrays (scaler, support vectors,
    dual coefficients) in float32, which gives the pipeline's answer (decisions within
    1e-4 of it) without its per-call overhead and with half the memory traffic.
    """

    def __init__(self, pipeline, card: dict[str, Any]):
        self.pipeline = pipeline
        self.card = card
        config = card.get("config", {})
        self.history = int(config.get("history", 1))
        self.history_step = int(config.get("history_step", 1))
        self.confirm = int(config.get("confirm", DEFAULT_CONFIRM))
        self._run = 0  # consecutive fall predictions so far
        self._readings: deque[np.ndarray] = deque(maxlen=(self.history - 1) * self.history_step + 1)
        scaler, svm = pipeline.named_steps["scale"], pipeline.named_steps["svm"]
        self._mean, self._scale = scaler.mean_, scaler.scale_
        self._vectors = np.ascontiguousarray(svm.support_vectors_, dtype=np.float32)
        self._sq = np.einsum("ij,ij->i", self._vectors, self._vectors)
        self._coef = svm.dual_coef_[0].astype(np.float32)
        self._intercept = float(svm.intercept_[0])
        self._gamma = np.float32(svm._gamma)
        # SVC's decision is positive for classes_[1].
        self._positive = int(svm.classes_[1])

    @property
    def features(self) -> int:
        return len(self._mean)

    def decision(self, features: np.ndarray) -> float:
        z = ((np.asarray(features, dtype=float) - self._mean) / self._scale).astype(np.float32)
        d2 = self._sq - 2.0 * (self._vectors @ z) + z @ z
        return float(self._coef @ np.exp(-self._gamma * d2) + self._intercept)

    def predicts_fall(self, features: np.ndarray) -> bool:
        """For one stacked sample."""
        positive = self.decision(features) > 0
        return positive == (self._positive == FALLS)

    def reset(self) -> None:
        self._readings.clear()
        self._run = 0

    def update(self, reading: np.ndarray) -> bool:
        """Take this step's reading; whether the predictor fires now: a fall predicted at
        this step and the `confirm - 1` before it."""
        self._readings.append(np.asarray(reading, dtype=float))
        last = len(self._readings) - 1
        parts = [self._readings[max(last - j * self.history_step, 0)] for j in range(self.history)]
        self._run = self._run + 1 if self.predicts_fall(np.concatenate(parts)) else 0
        return self._run >= self.confirm

    def predict_walk(self, readings: np.ndarray) -> np.ndarray:
        """Labels of every step of one walk's readings (each step's own prediction)."""
        return self.predict(stack_history(readings, self.history, self.history_step))

    def fires_walk(self, readings: np.ndarray) -> np.ndarray:
        """Whether the predictor fires at each step of one walk, as `update` would."""
        return confirmed(self.predict_walk(readings) == FALLS, self.confirm)

    def predict(self, features: np.ndarray) -> np.ndarray:
        return self.pipeline.predict(np.asarray(features, dtype=float))

    def save(self, folder: str | Path) -> None:
        import skops.io as sio

        from fallsafe.files import write_json

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{MODEL_FILE}.tmp"
        sio.dump(self.pipeline, tmp)
        tmp.replace(folder / MODEL_FILE)
        write_json(folder / CARD_FILE, self.card)

    @classmethod
    def load(cls, folder: str | Path) -> FallPredictor:
        """A predictor folder (predictor.skops and predictor.json), or the .skops file.
        Only scikit-learn's scaler, SVM and pipeline load: any other type is refused."""
        import skops.io as sio

        path = Path(folder)
        model = path / MODEL_FILE if path.is_dir() else path
        card_path = model.with_name(CARD_FILE)
        if not model.is_file():
            raise FallsafeError(f"fall predictor '{path}': no {MODEL_FILE} there")
        try:
            untrusted = set(sio.get_untrusted_types(file=model))
        except Exception as err:
            raise FallsafeError(
                f"fall predictor '{model}' is not a skops file ({_first_line(err)})"
            ) from None
        allowed = {
            "sklearn.pipeline.Pipeline",
            "sklearn.preprocessing._data.StandardScaler",
            "sklearn.svm._classes.SVC",
        }
        extra = sorted(untrusted - allowed)
        if extra:
            raise FallsafeError(
                f"fall predictor '{model}' holds types that are not a scaler and an SVM "
                f"({', '.join(extra)}); refusing to load it"
            )
        try:
            pipeline = sio.load(model, trusted=sorted(untrusted))
        except Exception as err:
            raise FallsafeError(
                f"fall predictor '{model}' does not load ({_first_line(err)})"
            ) from None
        if not _is_predictor_pipeline(pipeline):
            raise FallsafeError(
                f"fall predictor '{model}' is not a scaler and an SVM in a pipeline "
                "(expected steps 'scale': StandardScaler, 'svm': SVC)"
            )
        card: dict[str, Any] = {}
        if card_path.is_file():
            try:
                card = json.loads(card_path.read_text())
            except json.JSONDecodeError as err:
                raise FallsafeError(f"'{card_path}': not JSON ({err})") from None
            if not isinstance(card, dict):
                raise FallsafeError(f"'{card_path}': expected a JSON object")
        return cls(pipeline, card)


def _is_predictor_pipeline(obj: Any) -> bool:
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    if not isinstance(obj, Pipeline) or list(obj.named_steps) != ["scale", "svm"]:
        return False
    return isinstance(obj.named_steps["scale"], StandardScaler) and isinstance(
        obj.named_steps["svm"], SVC
    )


def _first_line(err: Exception) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def make_pipeline(C: float = 10.0, gamma: float | str = "scale"):
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    return Pipeline(
        [("scale", StandardScaler()), ("svm", SVC(kernel="rbf", C=C, gamma=gamma, cache_size=1000))]
    )


def fit(
    x: np.ndarray,
    y: np.ndarray,
    config: PredictorConfig,
    log=print,
    walks: np.ndarray | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Grid search C and gamma on a subset, then `cv_folds`-fold accuracy on all samples
    with the best, then the fit on all. Returns the pipeline and the figures.

    `walks` (each sample's walk) holds whole walks out of the search's folds and gives
    `cv_accuracy_by_walk`: a walk's samples are a few steps apart and alike, so folds that
    share walks (`cv_accuracy`, the thesis's protocol) partly test on what they trained on.
    """
    from sklearn.model_selection import (
        GridSearchCV,
        StratifiedGroupKFold,
        StratifiedKFold,
        cross_val_score,
    )

    if len(np.unique(y)) < 2:
        raise FallsafeError(
            f"fall predictor data hold one class only ({'falls' if y[0] else 'recovers'}): "
            "raise push_max or the number of samples"
        )
    rng = np.random.default_rng(config.seed)
    subset = rng.choice(len(y), min(len(y), config.search_samples), replace=False)
    grouped = walks is not None
    search = GridSearchCV(
        make_pipeline(),
        {"svm__C": config.C, "svm__gamma": config.gamma},
        cv=(StratifiedGroupKFold if grouped else StratifiedKFold)(
            3, shuffle=True, random_state=config.seed
        ),
        n_jobs=config.workers or None,
    )
    start = time.perf_counter()
    search.fit(x[subset], y[subset], groups=walks[subset] if grouped else None)
    best = {"C": search.best_params_["svm__C"], "gamma": search.best_params_["svm__gamma"]}
    log(f"grid search on {len(subset)} samples: best {best} ({time.perf_counter() - start:.0f} s)")
    pipeline = make_pipeline(**best)
    folds = StratifiedKFold(config.cv_folds, shuffle=True, random_state=config.seed)
    scores = cross_val_score(pipeline, x, y, cv=folds, n_jobs=config.workers or None)
    log(
        f"{config.cv_folds}-fold accuracy {scores.mean():.3f} ({time.perf_counter() - start:.0f} s)"
    )
    figures: dict[str, Any] = {
        "search": {
            "samples": int(len(subset)),
            "best": best,
            "accuracy": search.best_score_,
            "folds": "walks held out" if grouped else "samples shuffled",
        },
        "cv_accuracy": float(scores.mean()),
        "cv_accuracy_folds": [float(s) for s in scores],
    }
    if grouped:
        by_walk = cross_val_score(
            pipeline,
            x,
            y,
            groups=walks,
            cv=StratifiedGroupKFold(config.cv_folds, shuffle=True, random_state=config.seed),
            n_jobs=config.workers or None,
        )
        figures["cv_accuracy_by_walk"] = float(by_walk.mean())
        figures["cv_accuracy_by_walk_folds"] = [float(s) for s in by_walk]
        log(f"{config.cv_folds}-fold accuracy, walks held out, {by_walk.mean():.3f}")
    pipeline.fit(x, y)
    return pipeline, figures


def classification_figures(predictor: FallPredictor, x: np.ndarray, y: np.ndarray) -> dict:
    """Accuracy, and precision and recall for falls."""
    guess = predictor.predict(x)
    true_falls = int(np.sum((guess == FALLS) & (y == FALLS)))
    return {
        "samples": int(len(y)),
        "accuracy": float(np.mean(guess == y)),
        "precision_falls": float(true_falls / max(1, np.sum(guess == FALLS))),
        "recall_falls": float(true_falls / max(1, np.sum(y == FALLS))),
    }


def lead_times(predictor: FallPredictor, rollouts: Rollouts) -> dict[str, Any]:
    """For each fall: how long before it the predictor first fired after the push (s);
    the falls it missed, and the recovered walks it fired on after the push."""
    leads, missed, fired_on_recovery = [], 0, 0
    for i, (feats, times) in enumerate(zip(rollouts.features, rollouts.times, strict=True)):
        after = times >= rollouts.onset[i] - 1e-9
        fired = np.flatnonzero(after & predictor.fires_walk(feats))
        if rollouts.falls[i]:
            if len(fired):
                leads.append(float(rollouts.fall_time[i] - times[fired[0]]))
            else:
                missed += 1
        elif len(fired):
            fired_on_recovery += 1
    return {
        "falls": int(rollouts.falls.sum()),
        "median_lead_time_s": float(np.median(leads)) if leads else None,
        "lead_time_quartiles_s": [float(q) for q in np.percentile(leads, [25, 75])]
        if leads
        else None,
        "falls_missed": missed,
        "recoveries": int((~rollouts.falls).sum()),
        "recoveries_fired_on": fired_on_recovery,
    }


def false_alarms(
    predictor: FallPredictor, config: PredictorConfig, seconds: float = 60.0, seed: int = 0
) -> dict[str, Any]:
    """Firings per minute of unpushed walking by the default body (target 0)."""
    env = _make_env(config)
    obs, _ = env.reset(seed=seed, options={"pushes": []})
    predictor.reset()
    zero = np.zeros(env.action_space.shape)
    alarms, steps, fallen = 0, 0, False
    for _ in range(int(np.ceil(seconds / env.dt)) + 1):  # bounded in steps as well as time
        if env.data.time >= seconds - 1e-9:
            break
        alarms += predictor.update(obs)
        obs, _, fallen, _, _ = env.step(zero)
        steps += 1
        if fallen:
            break
    walked = float(env.data.time)
    return {
        "seconds": walked,
        "fell": bool(fallen),
        "alarm_steps": int(alarms),
        "alarms_per_minute": 60.0 * alarms / max(walked, 1e-9),
    }


def prediction_time(predictor: FallPredictor, x: np.ndarray, repeats: int = 2000) -> float:
    """Mean wall time of one `predicts_fall`, s (a measure, not a test)."""
    rows = x[np.arange(repeats) % len(x)]
    start = time.perf_counter()
    for row in rows:
        predictor.predicts_fall(row)  # one stacked sample, as `update` classifies it
    return (time.perf_counter() - start) / repeats


def train_predictor(
    config: PredictorConfig, out: str | Path, log=print, test_rollouts: int = 200
) -> dict[str, Any]:
    """Collect, fit, measure and save a predictor into `out`; returns its card."""
    out = Path(out)
    start = time.perf_counter()
    rollouts = collect_rollouts(config, rollouts_needed(config), log=log)
    rng = np.random.default_rng(config.seed)
    x, y, walks = label_samples(rollouts, config, rng)
    log(f"{len(y)} samples from {len(rollouts.onset)} walks, {np.mean(y == FALLS):.1%} falls")
    collected = time.perf_counter() - start
    pipeline, figures = fit(x, y, config, log, walks=walks)
    card: dict[str, Any] = {
        "method": "fall-predictor",
        "config": config.model_dump(),
        "seed": config.seed,
        "features": _feature_names(config),
        "data": {
            "walks": int(len(rollouts.onset)),
            "walks_fallen": int(rollouts.falls.sum()),
            "samples": int(len(y)),
            "falls_fraction": float(np.mean(y == FALLS)),
        },
    }
    predictor = FallPredictor(pipeline, card)
    test = collect_rollouts(config, test_rollouts, test_bodies=True, log=log)
    xt, yt, _ = label_samples(test, config, np.random.default_rng(config.seed + 1))
    metrics = {
        **figures,
        "training": classification_figures(predictor, x, y),
        "unseen_bodies": {**classification_figures(predictor, xt, yt), "walks": test_rollouts},
        "lead_time": lead_times(predictor, test),
        "false_alarms": false_alarms(predictor, config),
        "prediction_time_ms": 1e3 * prediction_time(predictor, x),
    }
    card.update(
        metrics=metrics,
        steps=int(sum(len(f) for f in rollouts.features)),
        wall_time_s=time.perf_counter() - start,
        collection_time_s=collected,
        versions=_versions(),
    )
    predictor.save(out)
    return card


def _feature_names(config: PredictorConfig) -> list[str]:
    from fallsafe.bodies import exo
    from fallsafe.tasks.assisted_walk import sensor_layout

    names = []
    hips = exo.actuated_joints(config.actuation)
    for part, where in sensor_layout(config.sensors, config.actuation).items():
        if part.startswith("hip"):
            names += [f"{part}:{j}" for j in hips]
        else:
            names += [f"{part}:{a}" for a in "xyz"[: where.stop - where.start]]
    dt = 0.02 * config.history_step  # the control step of fallsafe/AssistedWalk-v0
    return [
        f"{name}@-{j * dt:.2f}s" if j else name for j in range(config.history) for name in names
    ]


def _versions() -> dict[str, str]:
    import sklearn
    import skops

    from fallsafe.learn.artifacts import versions

    return {**versions(), "scikit_learn": sklearn.__version__, "skops": skops.__version__}
