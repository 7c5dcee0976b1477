"""Tests of the annealing matcher: conformance suite, accuracy against the
built-in ``global`` matcher on a synthetic shot, empty frames, the weights."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.errors import PluginError
from walkswap.match.base import MatchProblem
from walkswap.match.global_search import GlobalMatcher
from walkswap.testing import synthetic_walker
from walkswap.testing.conformance import check_matcher, matcher_tests
from walkswap.testing.scoring import score_motion
from walkswap_annealing import AnnealedParticleFilter
from walkswap_annealing.apf import _weights


@pytest.mark.parametrize("name, check", matcher_tests(AnnealedParticleFilter))
def test_conformance(name, check):
    check()


def test_check_matcher_measurements():
    got = check_matcher(AnnealedParticleFilter, options={"particles": 60, "layers": 4})
    assert got["position_error_m"] <= 0.25


@pytest.fixture(scope="module")
def shot():
    s = synthetic_walker(n_frames=30, width=320, height=180, seed=2)
    try:
        frames = np.array([n for n, _ in s.frames()])
        mattes = np.stack([s.true_matte(n) for n in frames])
        return frames, mattes, np.array(s.params, dtype=float), s.setup
    finally:
        s.close()


def test_more_accurate_than_global_at_a_similar_budget(shot):
    frames, mattes, truth, setup = shot
    problem = MatchProblem(frames=frames, mattes=mattes, setup=setup)
    apf = AnnealedParticleFilter(seed=0).fit(problem)
    # global: 150 x 8 candidates per frame ~ annealing's 200 x 6
    glob = GlobalMatcher(particles=150, seed=0).fit(problem)
    assert abs(apf.evaluations - glob.evaluations) <= 0.1 * glob.evaluations
    a, g = score_motion(apf.params, truth), score_motion(glob.params, truth)
    # Measured (OpenCV 5.1): annealing hips 2.4 deg, knees 5.5, 0 identity
    # switches; global hips 15.5, knees 10.5, 3 switches.
    for group in ("hips", "knees"):
        assert a["rmse"][group] <= g["rmse"][group], (group, a, g)
    assert a["rmse"]["hips"] < 6.0 and a["rmse"]["knees"] < 10.0, a
    assert a["identity_switches"] <= g["identity_switches"]
    assert a["identity_switches"] == 0
    assert a["rmse"]["position"] < 0.03
    assert np.all((apf.scores >= 0) & (apf.scores <= 1)) and apf.scores.mean() > 0.7


def test_empty_frames_are_no_person_and_the_filter_restarts(shot):
    frames, mattes, truth, setup = shot
    mattes = mattes.copy()
    mattes[[10, 11]] = False
    problem = MatchProblem(frames=frames, mattes=mattes, setup=setup)
    calls = []
    res = AnnealedParticleFilter(particles=80, layers=4).fit(
        problem, progress=lambda done, total: calls.append((done, total)))
    assert res.params.shape == (30, 9)
    assert np.all(np.isnan(res.params[[10, 11]]))
    assert res.reasons[10] == res.reasons[11] == "no person"
    assert_allclose(res.scores[[10, 11]], 0.0)
    ok = np.ones(30, bool)
    ok[[10, 11]] = False
    assert np.all(np.isfinite(res.params[ok]))
    assert all(r is None for r, k in zip(res.reasons, ok) if k)
    assert np.all((res.scores >= 0) & (res.scores <= 1)) and res.scores[ok].min() > 0.4
    assert res.stance[10] is None and set(res.stance[i] for i in np.flatnonzero(ok)) <= {"left", "right"}
    # after the gap the track restarts on the matte
    assert_allclose(res.params[12, 0], truth[12, 0], atol=0.1)
    assert calls[-1] == (30, 30) and len(calls) == 30
    assert res.evaluations > 0


def test_weights_have_the_survival_rate():
    rng = np.random.default_rng(1)
    e = rng.normal(size=500)
    for alpha in (0.2, 0.5, 0.8):
        w = _weights(e, alpha)
        assert_allclose(w.sum(), 1.0)
        assert_allclose(1.0 / (len(w) * np.sum(w * w)), alpha, rtol=1e-6)
        assert np.all(np.diff(w[np.argsort(e)]) >= 0)    # higher energy, higher weight


def test_bad_options_name_themselves():
    with pytest.raises(PluginError, match="output"):
        AnnealedParticleFilter(output="median")
    with pytest.raises(PluginError, match="alpha"):
        AnnealedParticleFilter(alpha=1.5)
