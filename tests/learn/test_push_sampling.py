import numpy as np
import pytest

from fallsafe.learn.push_sampling import AdaptivePushSampler, UniformPushSampler, f_alpha


def _sampler(**kw):
    args = dict(
        vertices=8,
        initial=5.0,
        magnitude_low=1.0,
        magnitude_high=51.0,
        k_low=0.8,
        k_high=1.1,
        update_every=4,
    )
    return AdaptivePushSampler(**{**args, **kw})


def test_f_alpha_rule():
    assert f_alpha(1.0) == pytest.approx(1.2)
    assert f_alpha(0.9) == pytest.approx(1.0)
    assert f_alpha(0.0) == pytest.approx(0.8)
    assert f_alpha(0.45) == pytest.approx(0.9)


def test_vertex_grows_under_success_and_shrinks_under_failure():
    s = _sampler()
    forward, backward = 0.0, np.pi
    for iteration in range(4):
        for _ in range(10):
            s.record(forward, True)
            s.record(backward, False)
        s.end_iteration()
        if iteration < 3:
            assert s.radii.tolist() == [5.0] * 8  # only every K = 4 iterations
    assert s.radii[0] == pytest.approx(5.0 * f_alpha(1.0))
    assert s.radii[4] == pytest.approx(5.0 * f_alpha(0.0))
    untouched = [1, 2, 3, 5, 6, 7]
    np.testing.assert_allclose(s.radii[untouched], 5.0)
    assert len(s.history) == 2 and s.history[0] == [5.0] * 8


def test_radii_stay_in_the_problem_range():
    s = _sampler(initial=50.0, update_every=1)
    for _ in range(5):
        s.record(0.0, True)
        s.end_iteration()
    assert s.radii[0] == 51.0
    s = _sampler(initial=1.1, update_every=1)
    for _ in range(5):
        s.record(0.0, False)
        s.end_iteration()
    assert s.radii[0] == 1.0


def test_magnitudes_follow_the_polygon():
    s = _sampler()
    s.radii[:] = [10, 20, 10, 20, 10, 20, 10, 20]
    rng = np.random.default_rng(0)
    for _ in range(200):
        direction, magnitude = s.sample(rng)
        f = s.radius(direction)
        assert 0.8 * f - 1e-9 <= magnitude <= 1.1 * f + 1e-9
    assert s.radius(0.0) == pytest.approx(10.0)
    assert s.radius(np.pi / 4) == pytest.approx(20.0)
    # Halfway between vertices the ray meets the straight edge between them.
    p0, p1 = np.array([10.0, 0.0]), 20 * np.array([np.cos(np.pi / 4), np.sin(np.pi / 4)])
    mid = np.pi / 8
    d = np.array([np.cos(mid), np.sin(mid)])
    t = s.radius(mid)
    cross = (t * d - p0)[0] * (p1 - p0)[1] - (t * d - p0)[1] * (p1 - p0)[0]
    assert cross == pytest.approx(0.0, abs=1e-9)


def test_sector_sampler_and_state_round_trip():
    s = _sampler(
        vertices=3,
        initial=41.0,
        magnitude_low=41.0,
        magnitude_high=81.0,
        k_low=0.7,
        direction_low=-np.pi / 4,
        direction_high=np.pi / 4,
    )
    np.testing.assert_allclose(s.directions, [-np.pi / 4, 0.0, np.pi / 4])
    rng = np.random.default_rng(1)
    for _ in range(100):
        direction, magnitude = s.sample(rng)
        assert -np.pi / 4 <= direction <= np.pi / 4 and 41.0 <= magnitude <= 81.0
    s.record(0.1, True)
    copy = _sampler(
        vertices=3,
        initial=1.0,
        magnitude_low=41.0,
        magnitude_high=81.0,
        k_low=0.7,
        direction_low=-np.pi / 4,
        direction_high=np.pi / 4,
    )
    copy.load_state_dict(s.state_dict())
    assert copy.state_dict() == s.state_dict()


def test_uniform_sampler_range():
    s = UniformPushSampler(1.0, 51.0)
    rng = np.random.default_rng(0)
    draws = np.array([s.sample(rng) for _ in range(500)])
    assert draws[:, 1].min() >= 1.0 and draws[:, 1].max() <= 51.0
    assert draws[:, 0].min() < -2.5 and draws[:, 0].max() > 2.5
