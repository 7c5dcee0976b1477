"""Histogram-mode background: hand-made answers and a brute-force oracle."""

from __future__ import annotations

import numpy as np
import pytest
from bg_reference import reference_plate
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.background import HistogramModeBackground, MedianBackground, build_plate
from walkswap.background.histogram import bin_centres, bin_edges


def stream(values, shape=(4, 5)):
    """Frames that are constant images of the given values, numbered from 1001."""
    frames = [np.full(shape + (3,), v, np.float32) for v in values]
    return lambda: ((1001 + i, f) for i, f in enumerate(frames))


def test_bins_are_uniform_in_the_gamma2_domain():
    edges = bin_edges(32, 1.0)
    assert_allclose(edges[[0, 16, 32]], [0.0, 0.25, 1.0])
    assert_allclose(bin_centres(4, 4.0), 4.0 * (np.array([0.5, 1.5, 2.5, 3.5]) / 4) ** 2)


def test_seven_a_three_b_gives_a_whatever_the_order():
    values = [0.3] * 7 + [0.7] * 3
    rng = np.random.default_rng(0)
    for _ in range(3):
        rng.shuffle(values)
        plate = build_plate(HistogramModeBackground(), stream(values))
        assert_allclose(plate, 0.3, rtol=1e-6)


def test_refinement_is_the_mean_of_the_samples_in_the_peak_bin():
    # With 32 bins, bin 17 is [0.2822, 0.3164) and bin 18 [0.3164, 0.3525).
    in_bin = [0.29, 0.30, 0.31, 0.295, 0.305]
    neighbour = [0.32, 0.33, 0.34]
    values = in_bin + neighbour + [0.7, 0.7]
    plate = build_plate(HistogramModeBackground(), stream(values))
    assert_allclose(plate, np.mean(in_bin), rtol=1e-6)


def test_one_pass_gives_the_bin_centre():
    model = HistogramModeBackground(refine="center")
    assert model.passes == 1
    plate = build_plate(model, stream([0.29, 0.30, 0.31, 0.7]))
    assert_allclose(plate, (17.5 / 32) ** 2, rtol=1e-6)


def test_ties_go_to_the_lower_bin():
    plate = build_plate(HistogramModeBackground(), stream([0.7, 0.3] * 5))
    assert_allclose(plate, 0.3, rtol=1e-6)


def test_hdr_values_keep_their_linear_value():
    # The top bin collects everything above range_max; its mean is kept.
    plate = build_plate(HistogramModeBackground(), stream([3.0] * 7 + [0.2] * 3))
    assert_allclose(plate, 3.0, rtol=1e-6)
    # Two HDR values share the top bin unless range_max separates them.
    shared = build_plate(HistogramModeBackground(), stream([3.0] * 7 + [6.0] * 3))
    assert_allclose(shared, 3.9, rtol=1e-6)
    apart = build_plate(HistogramModeBackground(range_max=8.0), stream([3.0] * 7 + [6.0] * 3))
    assert_allclose(apart, 3.0, rtol=1e-6)


def test_negative_samples_belong_to_the_bottom_bin():
    values = [-0.0004, 0.0002, 0.0, -0.0001, 0.5, 0.5]
    plate = build_plate(HistogramModeBackground(), stream(values))
    assert_allclose(plate, np.mean(values[:4]), rtol=1e-5, atol=1e-9)


def test_nan_samples_are_never_averaged():
    values = [0.3] * 6 + [np.nan] * 2 + [0.9]
    plate = build_plate(HistogramModeBackground(), stream(values))
    assert_allclose(plate, 0.3, rtol=1e-6)
    # A pixel that is mostly NaN: its bin (an end bin) has no finite sample
    # to average, so the plate falls back to that bin's centre.
    plate = build_plate(HistogramModeBackground(), stream([np.nan] * 3 + [0.3]))
    ends = bin_centres(32)[[0, -1]]
    assert np.all(np.isclose(plate, ends[0]) | np.isclose(plate, ends[1]))


def test_walker_present_in_the_first_frames_is_voted_out():
    # The first frames set the hot bins on the walker; the counts stay exact.
    values = [0.7] * 12 + [0.3] * 28
    plate = build_plate(HistogramModeBackground(), stream(values))
    assert_allclose(plate, 0.3, rtol=1e-6)
    values = [0.7] * 2 + [0.3] * 90  # stale hot bins are re-chosen after a batch
    plate = build_plate(HistogramModeBackground(), stream(values))
    assert_allclose(plate, 0.3, rtol=1e-6)


def walker_samples(rng, t=90, h=9, w=11, noise=0.01, dark=False):
    """Noisy static background plus a bright box that crosses the frame."""
    background = rng.uniform(0.0005 if dark else 0.02, 0.9, (h, w, 3))
    frames = background + noise * rng.standard_normal((t, h, w, 3))
    for i in range(t):
        x = (i * w) // t
        frames[i, 2:7, max(0, x - 2):x + 1] = rng.uniform(0.0, 1.0, 3)
    frames = frames.astype(np.float32)
    # Keep samples off the bin edges (of 32 and 64 bins), where float32
    # rounding in the quantiser and in the reference may disagree.
    for edge in bin_edges(64)[1:-1]:
        near = np.abs(frames - edge) < 1e-5
        frames[near] = np.float32(edge + 2e-5)
    return frames


@pytest.mark.parametrize("model_cls, statistic", [(HistogramModeBackground, "mode"),
                                                  (MedianBackground, "median")])
@pytest.mark.parametrize("bins", [32, 64])
@pytest.mark.parametrize("seed", [1, 2])
def test_streaming_model_matches_the_brute_force_reference(model_cls, statistic, bins, seed):
    samples = walker_samples(np.random.default_rng(seed), dark=seed == 2)
    frames = lambda: enumerate(samples)  # noqa: E731
    plate = build_plate(model_cls(bins=bins), frames)
    expected = reference_plate(samples, bins=bins, statistic=statistic)
    assert_allclose(plate, expected, rtol=2e-6, atol=1e-7)


def test_threads_give_the_same_plate():
    samples = walker_samples(np.random.default_rng(3), h=70, w=40)
    frames = lambda: enumerate(samples)  # noqa: E731
    one = build_plate(HistogramModeBackground(), frames)
    two = build_plate(HistogramModeBackground(threads=2), frames)
    assert_array_equal(one, two)


def test_plate_of_a_moving_blob_is_the_background():
    rng = np.random.default_rng(4)
    background = rng.uniform(0.05, 0.8, (48, 64, 3)).astype(np.float32)

    def frames():
        noise = np.random.default_rng(5)
        for i in range(60):
            f = background + np.float32(0.004) * noise.standard_normal(background.shape,
                                                                       dtype=np.float32)
            f[10:30, i:i + 8] = (0.9, 0.1, 0.1)
            yield 1 + i, f

    plate = build_plate(HistogramModeBackground(), frames)
    err = plate - background
    psnr = 10 * np.log10(1.0 / np.mean(err ** 2))
    assert psnr > 45.0


def test_shots_longer_than_the_counters_are_refused(monkeypatch):
    import walkswap.background.histogram as histogram
    from walkswap.errors import InputError

    monkeypatch.setattr(histogram, "_MAX_FRAMES", 5)
    with pytest.raises(InputError, match="longer than 5 frames"):
        build_plate(HistogramModeBackground(), stream([0.3] * 6))
