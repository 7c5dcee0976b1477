"""score_motion and stance_sliding against hand-made motions with known errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from walkswap.testing.scoring import GROUPS, SWAP, score_motion, stance_sliding, swap_sides


def _walk(n=60, period=30.0):
    """Nine parameters of an idealised walk: legs and arms in anti-phase."""
    t = np.arange(n) / period * 2 * np.pi
    p = np.zeros((n, 9))
    p[:, 0] = np.linspace(0.0, 2.0, n)
    p[:, 1], p[:, 2] = -15 * np.sin(t), 15 * np.sin(t)     # shoulders
    p[:, 3], p[:, 4] = 20 + 8 * np.sin(t), 20 - 8 * np.sin(t)  # elbows
    p[:, 5], p[:, 6] = 20 * np.sin(t), -20 * np.sin(t)     # hips
    p[:, 7] = 30 + 30 * np.cos(t)
    p[:, 8] = 30 - 30 * np.cos(t)                          # knees
    return p


def test_exact_motion_scores_zero():
    p = _walk()
    s = score_motion(p, p)
    assert all(s["rmse"][g] == 0.0 for g in (*GROUPS, "position"))
    assert s["identity_switches"] == 0 and s["frames"] == 60 and s["unfitted"] == 0
    assert not s["swapped"]


def test_known_offsets_give_their_rmse_per_group():
    p = _walk()
    est = p.copy()
    est[:, 0] += 0.03
    est[:, 5] += 3.0   # hip_l +3, hip_r -4: group RMSE sqrt((9 + 16) / 2)
    est[:, 6] -= 4.0
    est[:, 3:5] += 2.0
    s = score_motion(est, p)
    assert s["rmse"]["hips"] == pytest.approx(math.sqrt(12.5))
    assert s["rmse"]["elbows"] == pytest.approx(2.0)
    assert s["rmse"]["knees"] == 0.0 and s["rmse"]["shoulders"] == 0.0
    assert s["rmse"]["position"] == pytest.approx(0.03)


def test_globally_swapped_labels_are_scored_under_the_better_labeling():
    p = _walk()
    s = score_motion(swap_sides(p), p)
    assert s["swapped"] and s["rmse"]["hips"] == pytest.approx(0.0, abs=1e-12)
    assert s["identity_switches"] == 0
    assert list(SWAP[SWAP]) == list(range(9))


def test_a_swap_half_way_is_one_identity_switch():
    p = _walk(n=90)
    est = p.copy()
    est[45:] = swap_sides(p[45:])
    s = score_motion(est, p)
    assert s["identity_switches"] == 1
    # and the swapped half is an error the RMSE shows
    assert s["rmse"]["knees"] > 10.0


def test_unfitted_rows_count_as_failures_not_as_absent():
    p = _walk()
    est = p.copy()
    est[10] = np.nan
    est[20, 7] = np.nan          # one missing value makes the frame unfitted
    s = score_motion(est, p)
    assert s["unfitted"] == 2 and s["frames"] == 58
    assert all(math.isinf(s["rmse"][g]) for g in (*GROUPS, "position"))
    # the fitted frames alone are exact
    assert all(s["rmse_fitted"][g] == 0.0 for g in GROUPS)
    none = score_motion(np.full_like(p, np.nan), p)
    assert none["frames"] == 0 and math.isinf(none["rmse"]["knees"])


def test_bad_shapes_and_non_finite_truth_are_refused():
    p = _walk()
    with pytest.raises(ValueError, match="N, 9"):
        score_motion(p[:, :8], p[:, :8])
    with pytest.raises(ValueError, match="N, 9"):
        score_motion(p[:-1], p)
    bad = p.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ValueError, match="true"):
        score_motion(p, bad)


def _ankles(n=12):
    al = np.zeros((n, 3))
    ar = np.zeros((n, 3))
    al[:, 0] = 0.0
    ar[:, 0] = np.linspace(0.0, 1.2, n)
    return al, ar


def test_sliding_is_the_largest_drift_within_a_stance():
    al, ar = _ankles()
    stance = ["left"] * 6 + ["right"] * 6
    # the left ankle drifts 1 cm then 2.5 cm sideways (z) during its stance
    al[3, 2] = 0.01
    al[5, 2] = 0.025
    # the right ankle moves a lot while the left stands, then stays put
    ar[6:] = ar[6]
    ar[9, 0] += 0.004
    assert stance_sliding(al, ar, stance) == pytest.approx(0.025)
    # a still, planted foot does not slide; height (y) is not sliding
    al2 = np.zeros_like(al)
    al2[:, 1] = np.linspace(0.0, 0.1, len(al2))
    ar2 = np.zeros_like(ar)
    assert stance_sliding(al2, ar2, ["left"] * 6 + ["right"] * 6) == 0.0


def test_sliding_counts_a_missing_planted_ankle_as_a_failure():
    al, ar = _ankles()
    stance = ["left"] * 6 + ["right"] * 6
    ar[6:] = ar[6]
    al[2] = np.nan
    assert math.isinf(stance_sliding(al, ar, stance))
    # a missing ankle of the *swinging* foot is no sliding
    al, ar = _ankles()
    ar[6:] = ar[6]
    ar[2] = np.nan
    assert stance_sliding(al, ar, stance) == 0.0


def test_sliding_ignores_unknown_stance_and_checks_lengths():
    al, ar = _ankles()
    assert stance_sliding(al, ar, [None] * 12) == 0.0
    with pytest.raises(ValueError, match="same length"):
        stance_sliding(al, ar, ["left"] * 5)
