"""The smoothers of walkswap.match.smooth against closed forms and brute force."""

import itertools

import numpy as np
import pytest

from walkswap.match.smooth import best_path, cutoff_to_lambda, robust_whittaker, whittaker


def test_whittaker_keeps_a_straight_line_and_bridges_a_gap_on_it():
    t = np.arange(30.0)
    z = 2.0 + 0.5 * t
    w = np.ones(30)
    w[10:18] = 0.0                     # a gap: no data there
    z_gap = np.where(w > 0, z, np.nan)
    out = whittaker(z_gap, w, lam=50.0)
    # a line has no second difference: it is the penalty's null space
    assert np.allclose(out, z, atol=1e-8)


def test_cutoff_to_lambda_halves_a_sinusoid_of_that_period():
    period = 12.0
    lam = cutoff_to_lambda(period)
    n = 600
    t = np.arange(n)
    z = np.sin(2 * np.pi * t / period)
    out = whittaker(z, lam=lam)
    mid = slice(100, n - 100)          # away from the ends
    gain = np.std(out[mid]) / np.std(z[mid])
    assert gain == pytest.approx(0.5, abs=0.02)


def test_whittaker_prior_pulls_towards_the_prior():
    z = np.zeros(20)
    prior = np.full(20, 10.0)
    free = whittaker(z, lam=1.0)
    pulled = whittaker(z, lam=1.0, prior=prior, rho=1.0)
    assert np.allclose(free, 0.0, atol=1e-9)
    assert np.allclose(pulled, 5.0, atol=1e-6)     # equal weights: halfway


def test_robust_whittaker_downweights_an_outlier_frame():
    t = np.arange(40.0)
    z = np.sin(t / 6.0)
    z[20] += 5.0
    smooth, weights = robust_whittaker(z, lam=5.0)
    assert weights[20] < 0.2 * np.median(weights)
    assert abs(smooth[20] - np.sin(20 / 6.0)) < 0.3


def _brute_force(energy, values, weight):
    best, best_path_ = -np.inf, None
    for path in itertools.product(range(len(values)), repeat=energy.shape[1]):
        v = values[list(path)]
        score = energy[list(path), np.arange(len(path))].sum() \
            - weight * np.sum((v[2:] - 2 * v[1:-1] + v[:-2]) ** 2)
        if score > best:
            best, best_path_ = score, v
    return best_path_, best


@pytest.mark.parametrize("seed", range(4))
def test_best_path_is_the_exact_optimum(seed):
    rng = np.random.default_rng(seed)
    values = np.array([0.0, 1.0, 2.5, 4.0])
    energy = rng.normal(size=(4, 6))
    for weight in (0.0, 0.05, 0.5):
        path = best_path(energy, values, weight=weight)
        want, best = _brute_force(energy, values, weight)
        got = energy[[list(values).index(v) for v in path], np.arange(6)].sum() \
            - weight * np.sum((path[2:] - 2 * path[1:-1] + path[:-2]) ** 2)
        assert got == pytest.approx(best)
        assert np.array_equal(path, want)


def test_best_path_jumps_to_a_distant_peak_and_bridges_flat_frames():
    values = np.arange(0.0, 81.0, 4.0)
    n = 30
    truth = 20.0 + 40.0 * np.exp(-0.5 * ((np.arange(n) - 15) / 4.0) ** 2)
    energy = -0.01 * (values[:, None] - truth[None, :]) ** 2 / 16.0
    flat = np.r_[8:13, 18:23]
    energy[:, flat] = 0.0                           # the limb hidden: no information
    path = best_path(energy, values, weight=2e-4)
    seen = np.setdiff1d(np.arange(n), flat)
    assert np.max(np.abs(path[seen] - truth[seen])) <= 4.0
    # hidden frames are bridged smoothly, not left at an arbitrary value
    assert np.max(np.abs(path[flat] - truth[flat])) <= 12.0
    assert np.max(np.abs(np.diff(path, 2))) <= 12.0


def test_best_path_short_and_bad_input():
    values = np.array([0.0, 1.0, 2.0])
    e = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]])
    assert np.array_equal(best_path(e, values, weight=1.0), [1.0, 0.0])
    assert best_path(np.zeros((3, 0)), values, weight=1.0).shape == (0,)
    with pytest.raises(ValueError, match="energy must be"):
        best_path(np.zeros((2, 5)), values, weight=1.0)
