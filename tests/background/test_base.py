"""The background-model contract: options, the driver, errors that name the model."""

from __future__ import annotations

from importlib import metadata

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.background import (
    API_VERSION,
    BackgroundModel,
    HistogramModeBackground,
    MedianBackground,
    Option,
    build_plate,
    validate_options,
)
from walkswap.errors import InputError, PluginError, SequenceError


class Toy:
    name = "toy"
    api_version = API_VERSION
    options = {
        "count": Option(3, int, "a count", min=1, max=10),
        "gain": Option(1.0, float, "a gain", min=0.0),
        "mode": Option("a", str, "a mode", choices=("a", "b")),
        "flag": Option(False, bool, "a flag"),
    }


def test_defaults_are_merged_and_ints_accepted_for_floats():
    opts = validate_options(Toy, {"gain": 2}, "toy")
    assert opts == {"count": 3, "gain": 2.0, "mode": "a", "flag": False}
    assert isinstance(opts["gain"], float)


def test_unknown_option_suggests_the_closest_name():
    with pytest.raises(PluginError, match=r"unknown option 'cuont'; did you mean 'count'\?") as e:
        validate_options(Toy, {"cuont": 2}, "toy")
    assert e.value.plugin == "toy"


@pytest.mark.parametrize("options, message", [
    ({"count": "3"}, "option 'count' must be an integer"),
    ({"count": True}, "option 'count' must be an integer"),
    ({"count": 11}, "option 'count' must be <= 10"),
    ({"gain": -1.0}, "option 'gain' must be >= 0.0"),
    ({"gain": float("nan")}, "option 'gain' must be finite"),
    ({"mode": "c"}, "option 'mode' must be one of 'a', 'b'"),
    ({"flag": 1}, "option 'flag' must be true or false"),
])
def test_bad_values_name_the_option(options, message):
    with pytest.raises(PluginError, match=message):
        validate_options(Toy, options, "toy")


def test_builtin_models_validate_their_options():
    with pytest.raises(PluginError, match="plugin 'histogram-mode'.*did you mean 'bins'"):
        HistogramModeBackground(binz=16)
    with pytest.raises(PluginError, match="plugin 'median'.*'bins' must be >= 8"):
        MedianBackground(bins=4)


@pytest.mark.parametrize("cls", [HistogramModeBackground, MedianBackground])
def test_builtins_follow_the_protocol(cls):
    model = cls()
    assert isinstance(model, BackgroundModel)
    assert model.api_version == API_VERSION
    assert model.passes == 2
    assert set(cls.options) == {"bins", "range_max", "refine", "threads"}


def test_builtins_are_registered_as_entry_points():
    found = {ep.name: ep for ep in metadata.entry_points(group="walkswap.background_models")}
    assert found["histogram-mode"].load() is HistogramModeBackground
    assert found["median"].load() is MedianBackground


def counting_stream(n=4, shape=(2, 3, 3)):
    calls = []

    def frames():
        calls.append(1)
        for i in range(n):
            yield 1001 + i, np.full(shape, 0.25, np.float32)

    return frames, calls


def test_two_pass_model_reopens_the_stream_and_reports_progress():
    frames, calls = counting_stream()
    seen = []
    plate = build_plate(HistogramModeBackground(), frames,
                        progress=lambda done, total: seen.append((done, total)))
    assert len(calls) == 2
    # progress(done, total): every frame of both passes, the total once known
    assert seen == [(1, None), (2, None), (3, None), (4, None), (5, 8), (6, 8), (7, 8), (8, 8)]
    assert_allclose(plate, 0.25, rtol=1e-6)


def test_empty_stream_is_an_input_error():
    with pytest.raises(InputError, match="no frames"):
        build_plate(HistogramModeBackground(), lambda: iter(()))


def test_bad_frames_name_the_frame():
    good = np.zeros((2, 3, 3), np.float32)
    with pytest.raises(SequenceError, match="frame 8: frame size 4x2 differs"):
        build_plate(MedianBackground(), lambda: iter([(7, good), (8, np.zeros((2, 4, 3),
                                                                            np.float32))]))
    with pytest.raises(SequenceError, match="frame 7: expected an \\(H, W, 3\\) frame"):
        build_plate(MedianBackground(), lambda: iter([(7, np.zeros((2, 3, 4), np.float32))]))
    with pytest.raises(SequenceError, match="frame 7: expected float32 scene-linear"):
        build_plate(MedianBackground(), lambda: iter([(7, np.zeros((2, 3, 3), np.uint8))]))


def test_passes_must_see_the_same_frames():
    state = {"n": 3}

    def frames():
        n, state["n"] = state["n"], state["n"] - 1
        return ((i, np.zeros((2, 2, 3), np.float32)) for i in range(n))

    with pytest.raises(SequenceError, match="pass 2 .* saw 2 frames, pass 1 saw 3"):
        build_plate(HistogramModeBackground(), frames)


class Broken:
    name = "broken"
    api_version = API_VERSION
    options = {}
    passes = 1

    def __init__(self, result=None, fail=False):
        self.result, self.fail = result, fail

    def update(self, frame):
        if self.fail:
            raise ZeroDivisionError("oops")

    def background(self):
        return self.result


@pytest.mark.parametrize("model, message", [
    (Broken(result=np.zeros((2, 2, 3), np.float32)), r"returned shape \(2, 2, 3\), expected"),
    (Broken(result=np.full((3, 2, 3), np.nan, np.float32)), "returned 18 non-finite values"),
    (Broken(result=np.zeros((3, 2, 3), np.int32)), "returned dtype int32"),
    (Broken(fail=True), "frame 0: update failed: ZeroDivisionError: oops"),
])
def test_misbehaving_models_are_named(model, message):
    with pytest.raises(PluginError, match=message) as e:
        build_plate(model, lambda: iter([(0, np.zeros((3, 2, 3), np.float32))]))
    assert e.value.plugin == "broken"


def test_two_pass_model_used_by_hand_must_run_both_passes():
    model = HistogramModeBackground()
    model.update(np.zeros((2, 2, 3), np.float32))
    with pytest.raises(PluginError, match="needs its second pass"):
        model.background()


def test_one_pass_model_needs_neither_passes_nor_begin_pass():
    class Mean:
        name = "mean"
        api_version = API_VERSION
        options = {}

        def __init__(self):
            self.total, self.n = 0.0, 0

        def update(self, frame):
            self.total, self.n = self.total + frame, self.n + 1

        def background(self):
            return (self.total / self.n).astype(np.float32)

    model = Mean()
    assert isinstance(model, BackgroundModel)
    frames = [np.full((2, 2, 3), v, np.float32) for v in (0.2, 0.4)]
    assert_allclose(build_plate(model, lambda: enumerate(frames)), 0.3, rtol=1e-6)
