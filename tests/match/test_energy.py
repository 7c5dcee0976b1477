import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.match.energy import (COUNT_COLUMNS, DEFAULT_SPLINE_SCALE, e_model,
                                   e_model_from_counts, e_spline, iou_from_counts,
                                   total_energy)


def masks():
    # S: matte, 2x3 block; M: model, 2x2 block overlapping one column less
    S = np.zeros((4, 5), bool)
    S[1:3, 0:3] = True          # 6 pixels
    M = np.zeros((4, 5), bool)
    M[1:3, 1:4] = True          # 6 pixels; overlap columns 1-2 -> 4 pixels
    return S, M


def test_e_model_on_hand_made_masks():
    S, M = masks()
    # 2*4 overlap - 2 model-only - 2 matte-only
    assert e_model(S, M) == 8 - 2 - 2
    assert e_model(S, S) == 2 * 6
    assert e_model(S, np.zeros_like(S)) == -6
    assert e_model(np.zeros_like(S), M) == -6
    with pytest.raises(ValueError, match="S, M"):
        e_model(S, M[:3])


def test_counts_order_and_energy_from_counts():
    assert COUNT_COLUMNS == ("overlap", "matte", "model")
    S, M = masks()
    counts = np.array([[4, 6, 6], [6, 6, 6], [0, 6, 0], [0, 0, 6]])
    assert_allclose(e_model_from_counts(counts), [4, 12, -6, -6])
    assert e_model_from_counts(counts)[0] == e_model(S, M)
    assert_allclose(iou_from_counts(counts), [4 / 8, 1.0, 0.0, 0.0])
    assert_allclose(iou_from_counts([0, 0, 0]), [0.0])
    with pytest.raises(ValueError, match="counts"):
        e_model_from_counts(np.zeros((2, 2)))


def test_second_difference_roughness_by_hand():
    assert e_spline([0.0, 1.0, 2.0, 3.0]) == 0.0              # a line is smooth
    assert e_spline([0.0, 1.0, 0.0, 1.0]) == 4.0 + 4.0        # (-2)^2 + 2^2
    # NaN frames drop out: the only complete triple is (2, 3, 4), a line
    assert e_spline([0.0, 5.0, np.nan, 2.0, 3.0, 4.0]) == 0.0
    cols = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0]])
    assert_allclose(e_spline(cols), [0.0, 4.0])
    assert e_spline([1.0, 2.0]) == 0.0


def test_smoothing_spline_residual_is_small_for_smooth_and_large_for_noise():
    t = np.linspace(0, 2 * np.pi, 60)
    smooth = np.sin(t)
    rng = np.random.default_rng(0)
    noisy = smooth + rng.normal(0, 0.3, t.size)
    noisy[[5, 30]] = np.nan
    r_s = e_spline(smooth, kind="smoothing_spline")
    r_n = e_spline(noisy, kind="smoothing_spline")
    assert r_s < 1e-3
    assert r_n > 1.0
    with pytest.raises(ValueError, match="kind"):
        e_spline(smooth, kind="wavelet")


def test_total_energy_combines_terms_with_per_parameter_units():
    n = 5
    params = np.zeros((n, 9))
    params[:, 0] = [0.0, 0.01, 0.0, 0.01, 0.0]    # 1 cm zig-zag: (2,2,2)² per triple
    params[2, 5] = 1.0                             # one 1° spike in hip_l
    em = np.array([10.0, 20.0, np.nan, 30.0, 40.0])
    # position: d2 = -2, +2, -2 (in cm) -> 12; hip spike: 1, -2, 1 -> 6
    assert_allclose(total_energy(em, params), -100.0 + 12.0 + 6.0)
    assert_allclose(total_energy(em, params, w_m=2.0, w_s=0.5), -200.0 + 9.0)
    scale = np.array(DEFAULT_SPLINE_SCALE) * 2.0
    assert_allclose(total_energy(em, params, scale=scale), -100.0 + 18.0 / 4.0)
    with pytest.raises(ValueError, match="params"):
        total_energy(em, params[:, :8])
    with pytest.raises(ValueError, match="w_m"):
        total_energy(em, params, w_m=-1.0)
