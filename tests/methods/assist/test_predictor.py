import numpy as np
import pytest

from fallsafe.errors import FallsafeError
from fallsafe.methods.assist.predictor import (
    FALLS,
    RECOVERS,
    FallPredictor,
    PredictorConfig,
    Rollouts,
    _make_env,
    confirmed,
    fit,
    label_samples,
    make_pipeline,
    push_walk,
    stack_history,
)


def _rollouts() -> Rollouts:
    """Two walks at 50 Hz from 0 to 4 s: the first falls at 2.3 s, the second recovers."""
    times = np.round(np.arange(0, 4.0, 0.02), 3)
    features = [np.column_stack([times, np.full_like(times, k)]) for k in (0, 1)]
    return Rollouts(
        features=features,
        times=[times, times],
        onset=np.array([2.0, 2.0]),
        fall_time=np.array([2.3, np.nan]),
        magnitude=np.array([900.0, 100.0]),
        direction_deg=np.array([90.0, 0.0]),
    )


def test_samples_after_the_push_take_the_walks_label_and_stop_at_the_fall():
    config = PredictorConfig(
        per_rollout=10, window=0.5, window_start=0.0, history=1, unpushed_fraction=0.5
    )
    x, y, which = label_samples(_rollouts(), config, np.random.default_rng(0))
    t = x[:, 0]
    after = t >= 2.0 - 1e-9
    falling = which == 0
    # The falling walk's samples after the push are 'falls', all before its fall...
    assert np.all(y[falling & after] == FALLS)
    assert t[falling & after].max() < 2.3
    # ...the recovering walk's are 'recovers', within the window...
    assert np.all(y[~falling] == RECOVERS)
    assert t[~falling & after].max() < 2.5
    # ...and those before the push are 'recovers' too, as many as the pushed ones.
    assert np.all(y[~after] == RECOVERS)
    assert np.sum(~after & ~falling) == 10 and np.sum(after & ~falling) == 10
    assert np.sum(after & falling) == 10  # 15 steps before the fall, 10 drawn


def test_samples_take_their_features_from_a_given_map_of_the_readings():
    config = PredictorConfig(per_rollout=5, window=0.1, window_start=0.0, history=3)
    x, y, which = label_samples(
        _rollouts(), config, np.random.default_rng(0), features=lambda r: 2.0 * r[:, :1]
    )
    assert x.shape[1] == 1  # the map's one column, not the config's three readings
    after = x[:, 0] >= 4.0 - 1e-9  # twice each sample's time
    assert np.all((x[after, 0] < 4.2) & (y[after] == (which[after] == 0)))


@pytest.fixture(scope="module")
def config():
    return PredictorConfig(bodies="default", horizon=2.0)


def test_the_window_starts_late_and_samples_stack_earlier_readings():
    config = PredictorConfig(
        per_rollout=5,
        window=0.1,
        window_start=0.2,
        history=3,
        history_step=5,
        unpushed_fraction=0.0,
    )
    x, y, which = label_samples(_rollouts(), config, np.random.default_rng(0))
    assert x.shape == (10, 6)  # 5 per walk, 3 readings of 2 numbers each
    t = x[:, 0]
    assert np.all((t >= 2.2 - 1e-9) & (t < 2.3))
    # The stacked readings are 5 steps (0.1 s) and 10 steps before each sample's.
    assert np.allclose(x[:, 2], t - 0.1) and np.allclose(x[:, 4], t - 0.2)
    assert np.array_equal(stack_history(np.arange(4.0)[:, None], 2, 2)[:, 1], [0, 0, 0, 1])


def test_a_strong_push_falls_and_a_weak_one_recovers(config):
    env = _make_env(config)
    rng = np.random.default_rng(0)
    strong = push_walk(env, config.model_copy(update={"push_max": 1e-3}), rng, None)
    assert np.isnan(strong["fall_time"])  # a 0 N push: walks on
    assert strong["times"][-1] >= strong["onset"] + 2.0
    big = config.model_copy(update={"push_max": 10000.0})
    fell = [push_walk(env, big, np.random.default_rng(s), None) for s in range(4)]
    falls = [w for w in fell if w["magnitude"] > 4000.0]
    assert falls and all(np.isfinite(w["fall_time"]) for w in falls)
    assert all(len(w["features"]) == len(w["times"]) for w in fell)
    assert fell[0]["features"].shape[1] == env.observation_space.shape[0]


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    """A predictor fitted on two separable clusters."""
    rng = np.random.default_rng(0)
    x = np.vstack([rng.normal(0.0, 1.0, (200, 10)), rng.normal(2.5, 1.0, (200, 10))])
    y = np.array([RECOVERS] * 200 + [FALLS] * 200)
    config = PredictorConfig(search_samples=200, cv_folds=3, workers=1)
    pipeline, figures = fit(x, y, config, log=lambda _: None)
    predictor = FallPredictor(pipeline, {"figures": figures})
    folder = tmp_path_factory.mktemp("predictor")
    predictor.save(folder)
    return predictor, folder, x, y, figures


def test_fit_cross_validates_and_separates_the_classes(fitted):
    predictor, _, x, y, figures = fitted
    assert figures["cv_accuracy"] > 0.9
    assert len(figures["cv_accuracy_folds"]) == 3
    assert np.mean(predictor.predict(x) == y) > 0.9


def test_folds_that_hold_walks_out_do_not_score_what_the_walk_gave_away():
    # 60 walks of 10 alike samples; each walk's label is drawn at random, so only a model
    # that has seen the walk can tell it.
    rng = np.random.default_rng(0)
    centres, labels = rng.normal(0.0, 3.0, (60, 4)), rng.integers(0, 2, 60)
    walks = np.repeat(np.arange(60), 10)
    x = centres[walks] + rng.normal(0.0, 0.05, (600, 4))
    y = np.where(labels[walks] == 1, FALLS, RECOVERS)
    config = PredictorConfig(search_samples=600, cv_folds=3, workers=1, C=[10.0], gamma=[1.0])
    _, figures = fit(x, y, config, log=lambda _: None, walks=walks)
    assert figures["cv_accuracy"] > 0.9  # folds share walks
    assert figures["cv_accuracy_by_walk"] < 0.7  # chance, about
    assert len(figures["cv_accuracy_by_walk_folds"]) == 3
    assert figures["search"]["folds"] == "walks held out"


def test_one_reading_gets_the_pipelines_answer(fitted):
    predictor, _, x, _, _ = fitted
    batch = predictor.predict(x)
    single = np.array([FALLS if predictor.predicts_fall(row) else RECOVERS for row in x])
    decision = predictor.pipeline.decision_function(x)
    # float32 arithmetic: labels agree wherever the decision is not within 1e-3 of 0.
    assert np.array_equal(single[np.abs(decision) > 1e-3], batch[np.abs(decision) > 1e-3])
    assert np.allclose([predictor.decision(row) for row in x[:50]], decision[:50], atol=1e-4)


def test_online_updates_give_the_batch_answer_on_stacked_readings():
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 1.0, (300, 6))
    y = np.where(x[:, 0] + x[:, 4] > 1.0, FALLS, RECOVERS)
    card = {"config": {"history": 3, "history_step": 2, "confirm": 1}}
    predictor = FallPredictor(make_pipeline(C=10.0).fit(x, y), card)
    walk = rng.normal(0.0, 1.0, (40, 2))
    predictor.reset()
    online = [FALLS if predictor.update(r) else RECOVERS for r in walk]
    assert np.array_equal(online, predictor.predict_walk(walk))
    assert len(set(online)) == 2


def test_the_predictor_fires_only_after_confirm_fall_predictions_in_a_row():
    positive = np.array([1, 1, 0, 1, 1, 1, 1, 0, 1], dtype=bool)
    assert confirmed(positive, 1).tolist() == positive.tolist()
    assert confirmed(positive, 3).tolist() == [0, 0, 0, 0, 0, 1, 1, 0, 0]
    rng = np.random.default_rng(2)
    x = rng.normal(0.0, 1.0, (300, 2))
    predictor = FallPredictor(
        make_pipeline(C=10.0).fit(x, np.where(x[:, 0] > 0.0, FALLS, RECOVERS)),
        {"config": {"confirm": 3}},
    )
    walk = np.array([[2.0, 0.0]] * 2 + [[-2.0, 0.0]] + [[2.0, 0.0]] * 4)  # falls, then not
    predictor.reset()
    online = [predictor.update(r) for r in walk]
    assert online == [False, False, False, False, False, True, True]
    assert predictor.fires_walk(walk).tolist() == online


def test_saved_predictor_loads_back_the_same(fitted):
    predictor, folder, x, _, _ = fitted
    loaded = FallPredictor.load(folder)
    assert np.array_equal(loaded.predict(x), predictor.predict(x))
    assert loaded.card["figures"]["cv_accuracy"] == predictor.card["figures"]["cv_accuracy"]


def test_bad_predictor_files_are_refused(tmp_path):
    with pytest.raises(FallsafeError, match="no predictor.skops"):
        FallPredictor.load(tmp_path)
    (tmp_path / "predictor.skops").write_bytes(b"not a zip")
    with pytest.raises(FallsafeError, match="not a skops file"):
        FallPredictor.load(tmp_path)
    import skops.io as sio
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import Pipeline

    other = tmp_path / "other"
    other.mkdir()
    rng = np.random.default_rng(0)
    model = Pipeline([("lr", LogisticRegression())]).fit(rng.normal(size=(20, 2)), [0, 1] * 10)
    sio.dump(model, other / "predictor.skops")
    with pytest.raises(FallsafeError, match="not a scaler and an SVM"):
        FallPredictor.load(other)


def test_one_class_data_is_refused():
    x = np.zeros((50, 3))
    with pytest.raises(FallsafeError, match="one class"):
        fit(x, np.zeros(50, int), PredictorConfig(), log=lambda _: None)
    with pytest.raises(ValueError, match="push_max"):
        PredictorConfig(push_max=float("inf"))
    assert make_pipeline().named_steps["svm"].kernel == "rbf"
