"""The plugin conformance suite on the built-ins and on every distribution under plugins/.

Also: the suite catches broken plugins, and the OpenCV plugin (walkswap-opencv)
specifically: plates and masks of its five models, option checks, the
missing-contrib message and ``walkswap plate --model mog2`` through the CLI.
The suite's shot (30 frames of 160 x 90 px) is rendered once per process.
"""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.background import build_plate
from walkswap.errors import PluginError, SequenceError
from walkswap.plugins import GROUPS, list_plugins, load_plugin
from walkswap.testing.conformance import (
    BACKGROUND_MODEL_CHECKS,
    MATCHER_CHECKS,
    background_model_tests,
    check_background_model,
    check_matcher,
    conformance_shot,
    matcher_tests,
    plate_psnr,
)


REPO = Path(__file__).resolve().parents[2]
PLUGINS_DIR = REPO / "plugins"
BUILTINS = [("background", "histogram-mode"), ("background", "median"),
            ("matcher", "stepwise"), ("matcher", "global")]
OPENCV_MODELS = ("mog2", "knn", "gsoc", "cnt", "lsbp")
CHECKS = {"background": BACKGROUND_MODEL_CHECKS, "matcher": MATCHER_CHECKS}


def _norm(dist):
    return (dist or "").lower().replace("_", "-")


def _distribution_plugins():
    """(kind, name, distribution, folder) for plugins/*/pyproject.toml and installed walkswap-*."""
    found = {}
    for pyproject in sorted(PLUGINS_DIR.glob("*/pyproject.toml")):
        project = tomllib.loads(pyproject.read_text(encoding="utf-8")).get("project", {})
        dist = _norm(project.get("name"))
        for kind, group in GROUPS.items():
            for name in project.get("entry-points", {}).get(group, {}):
                found[(kind, name, dist)] = f"plugins/{pyproject.parent.name}"
    for info in list_plugins():
        dist = _norm(info.distribution)
        if dist.startswith("walkswap-"):
            found.setdefault((info.kind, info.name, dist), None)
    return sorted((k, n, d, folder) for (k, n, d), folder in found.items())


def _suite(kind, cls):
    return dict(background_model_tests(cls) if kind == "background" else matcher_tests(cls))


def _cases(entries):
    return [pytest.param(*entry, check, id=f"{entry[0]}-{entry[1]}-{check}")
            for entry in entries for check in CHECKS[entry[0]]]


# ---------------------------------------------------------------------------
# the suite on the built-ins and the distributions

@pytest.mark.parametrize("kind, name, check", _cases(BUILTINS))
def test_builtin_conforms(kind, name, check):
    _suite(kind, load_plugin(kind, name))[check]()


def _installed_plugin(kind, name, dist, folder):
    """The plugin class, or skip with the reason it is not available."""
    where = folder or "an installed distribution"
    try:
        metadata.distribution(dist)
    except metadata.PackageNotFoundError:
        pytest.skip(f"{kind} plugin {name!r}: its distribution {dist} ({where}) is not "
                    f"installed; run: python -m pip install -e {folder or dist}")
    winner = {p.name: _norm(p.distribution) for p in list_plugins(kind)}.get(name)
    if winner != dist:
        pytest.skip(f"{kind} plugin {name!r} of {dist} is shadowed by {winner}, which "
                    f"registers the same name")
    return load_plugin(kind, name)


DISTRIBUTION_PLUGINS = _distribution_plugins()


def test_the_repository_plugins_are_discovered():
    names = {(k, n, d) for k, n, d, _ in DISTRIBUTION_PLUGINS}
    for model in OPENCV_MODELS:
        assert ("background", model, "walkswap-opencv") in names
    assert ("background", "temporal-mean", "walkswap-example") in names


@pytest.mark.parametrize("kind, name, dist, folder, check", _cases(DISTRIBUTION_PLUGINS))
def test_distribution_plugin_conforms(kind, name, dist, folder, check):
    cls = _installed_plugin(kind, name, dist, folder)
    _suite(kind, cls)[check]()


# ---------------------------------------------------------------------------
# the suite catches broken plugins

class _MeanKeepingFrames:
    """Keeps every frame it is given and averages them at the end (not streaming)."""

    name = "keeps-frames"
    api_version = 1
    options = {}

    def __init__(self, **options):
        from walkswap.options import validate_options

        validate_options(self.options, options, plugin=self.name)
        self.frames = []

    def update(self, frame):
        self.frames.append(frame)

    def background(self):
        return np.nan_to_num(np.mean(self.frames, axis=0)).astype(np.float32)


class _EncodedPlate(_MeanKeepingFrames):
    """Returns sRGB-encoded values instead of scene-linear ones."""

    name = "encoded"

    def update(self, frame):
        self.frames.append(np.nan_to_num(frame).copy())

    def background(self):
        from walkswap.io.color import linear_to_srgb

        return linear_to_srgb(np.median(self.frames, axis=0)).astype(np.float32)


class _IgnoresOptions(_EncodedPlate):
    name = "ignores-options"

    def __init__(self, **options):
        self.frames = []

    def background(self):
        return np.median(self.frames, axis=0).astype(np.float32)


class _NanMean(_IgnoresOptions):
    """A plain running mean that lets NaN through."""

    name = "nan-mean"

    def __init__(self, **options):
        from walkswap.options import validate_options

        validate_options(self.options, options, plugin=self.name)
        self.sum, self.n = 0.0, 0

    def update(self, frame):
        self.sum = self.sum + frame.astype(np.float64)
        self.n += 1

    def background(self):
        return (self.sum / self.n).astype(np.float32)


@pytest.mark.parametrize("cls, check, message", [
    (_MeanKeepingFrames, "streaming", "keeps references to the frames"),
    (_EncodedPlate, "plate", r"plate PSNR \d+\.\d dB over the frame"),
    (_IgnoresOptions, "options", "unknown option .* was accepted"),
    (_NanMean, "damaged_frames", "non-finite values"),
])
def test_the_suite_catches_a_broken_background_model(cls, check, message):
    tests = dict(background_model_tests(cls))
    with pytest.raises(AssertionError, match=f"background model '{cls.name}', check "
                                             f"'{check}': .*{message}"):
        tests[check]()


class _ConstantMatcher:
    """Claims a perfect standing fit at position 0 in every frame."""

    name = "constant"
    api_version = 1
    options = {}

    def __init__(self, **options):
        from walkswap.options import validate_options

        self.config = validate_options(self.options, options, plugin=self.name)

    def fit(self, problem, *, progress=None):
        from walkswap.match.base import MatchResult

        n = len(problem.frames)
        return MatchResult(params=np.zeros((n, 9)), scores=np.ones(n), reasons=(None,) * n,
                           stance=("left",) * n, gait={"period_frames": None, "footholds": []})


def test_the_suite_catches_a_matcher_without_reasons():
    tests = dict(matcher_tests(_ConstantMatcher))
    tests["protocol"]()
    tests["options"]()
    with pytest.raises(AssertionError, match="matcher 'constant', check 'fit': frame 1008 "
                                             "has no person .* but no reason"):
        tests["fit"]()
    with pytest.raises(AssertionError, match="check 'no_person': .*score 0 everywhere"):
        tests["no_person"]()


def test_check_functions_return_measurements():
    shot = conformance_shot()
    assert shot.plate.shape == (90, 160, 3) and len(shot.frames) == 30
    # A perfect plate scores infinity; the suite's numbers come from the same function.
    assert plate_psnr(shot.plate, shot.plate) == np.inf
    assert_allclose(plate_psnr(shot.plate + 0.01, shot.plate), 40.0, rtol=1e-6)
    got = check_background_model(load_plugin("background", "median"))
    assert got["psnr_db"] >= 25.0 and got["damaged_frames"] == "finite plate"
    got = check_matcher(load_plugin("matcher", "global"), options={"particles": 60})
    assert got["position_error_m"] <= 0.25 and got["no_person"] == "scores 0 with reasons"


# ---------------------------------------------------------------------------
# walkswap-opencv

@pytest.fixture(scope="module")
def opencv():
    try:
        import walkswap_opencv
    except ImportError:
        pytest.skip("walkswap-opencv is not installed: "
                    "python -m pip install -e plugins/walkswap-opencv")
    return walkswap_opencv


def _opencv_model(name, **options):
    return load_plugin("background", name)(**options)


def _dilate(mask, r):
    import cv2

    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(mask.astype(np.uint8), k).astype(bool)


@pytest.mark.parametrize("name", OPENCV_MODELS)
def test_opencv_model_makes_a_plate_and_a_mask(opencv, name):
    shot = conformance_shot()
    model = _opencv_model(name)
    plate = build_plate(model, shot.stream())
    assert plate.shape == (90, 160, 3) and plate.dtype == np.float32
    assert np.all(np.isfinite(plate))
    assert plate_psnr(plate, shot.plate) >= 25.0
    # The mask of a frame fed after the whole shot: it finds the walker, and
    # away from the walker's path it is background.
    i = 15
    number, frame = shot.frames[i]
    mask = model.foreground(frame.copy())
    assert mask.shape == (90, 160) and mask.dtype == bool
    truth = shot.mattes[i]
    # Measured with OpenCV 5.1: MOG2 finds 51 % (its shadow test takes some of
    # the dark trousers for shadow), KNN 68 %, GSOC, CNT and LSBP 90-98 %.
    recall = np.count_nonzero(mask & truth) / np.count_nonzero(truth)
    assert recall >= 0.4, f"{name}: found {recall:.0%} of the walker in frame {number}"
    away = ~_dilate(shot.path, 4)
    assert np.count_nonzero(mask & away) <= 0.01 * np.count_nonzero(away)


@pytest.mark.parametrize("name", ["mog2", "knn"])
def test_shadows_count_as_background(opencv, name):
    rng = np.random.default_rng(0)

    def grey():
        return (0.2 + rng.normal(0.0, 0.002, (20, 30, 3))).astype(np.float32)

    for detect in (True, False):
        model = _opencv_model(name, detectShadows=detect)
        for _ in range(40):
            model.update(grey())
        frame = grey()
        frame[5:15, 5:12] *= 0.6                  # a shadow: darker, same chromaticity
        frame[5:15, 18:25] = (0.6, 0.1, 0.1)      # a red object
        mask = model.foreground(frame)
        assert not mask[5:15, 5:12].any() if detect else mask[5:15, 5:12].all()
        assert mask[5:15, 18:25].all()
        assert not mask[:, 26:].any() and not mask[:, :4].any()


def test_mog2_learning_rate_zero_keeps_the_first_frame(opencv):
    from walkswap.io.color import linear_to_srgb_codes, srgb_decode_lut

    shot = conformance_shot()
    plate = build_plate(_opencv_model("mog2", learning_rate=0.0), shot.stream())
    first = srgb_decode_lut(8)[linear_to_srgb_codes(shot.frames[0][1], 8)]
    # One 8-bit step at the brightest value of the shot bounds the rounding.
    step = float(srgb_decode_lut(8)[255] - srgb_decode_lut(8)[254])
    assert_allclose(plate, first, atol=step)


def test_cnt_per_channel_gives_colour_and_grey_without(opencv):
    shot = conformance_shot()
    colour = build_plate(_opencv_model("cnt"), shot.stream())
    grey = build_plate(_opencv_model("cnt", per_channel=False), shot.stream())
    assert_allclose(grey[..., 0], grey[..., 1])
    assert_allclose(grey[..., 0], grey[..., 2])
    assert np.abs(colour[..., 0] - colour[..., 2]).max() > 0.05
    assert plate_psnr(colour, shot.plate) > plate_psnr(grey, shot.plate)


@pytest.mark.parametrize("name, options, message", [
    ("knn", {"learning_rate": 0.0}, "'learning_rate': KNN takes -1 .* ignores 0"),
    ("knn", {"learning_rate": 1.0}, "'learning_rate'"),
    ("mog2", {"learning_rate": 1.0}, "'learning_rate': MOG2 takes -1"),
    ("mog2", {"learning_rate": -0.5}, "'learning_rate'"),
    ("cnt", {"learning_rate": 1.0}, "'learning_rate': CNT"),
    ("gsoc", {"learning_rate": -0.2}, "'learning_rate': GSOC"),
    ("lsbp", {"learning_rate": 0.1}, "unknown option 'learning_rate'"),
    ("lsbp", {"Tlower": 40.0}, "'Tlower' and 'Tupper'"),
    ("gsoc", {"blinkingSupressionDecay": 1.0}, "'blinkingSupressionDecay'"),
    ("knn", {"kNNSamples": 9}, "'kNNSamples'"),
    ("mog2", {"varMin": 20.0}, "'varMin'"),
    ("mog2", {"histroy": 50}, "unknown option 'histroy'; did you mean 'history'"),
])
def test_opencv_options_are_checked(opencv, name, options, message):
    with pytest.raises(PluginError, match=message) as info:
        _opencv_model(name, **options)
    assert info.value.plugin == name


def test_opencv_rates_that_are_honoured_are_accepted(opencv):
    assert _opencv_model("gsoc", learning_rate=0.0).config["learning_rate"] == 0.0
    assert _opencv_model("knn", learning_rate=0.05).config["learning_rate"] == 0.05
    assert _opencv_model("cnt", learning_rate=0.0).config["learning_rate"] == 0.0


@pytest.mark.parametrize("name", ["gsoc", "cnt", "lsbp"])
def test_missing_contrib_module_is_a_clear_error(opencv, monkeypatch, name):
    import cv2

    monkeypatch.delattr(cv2, "bgsegm")
    with pytest.raises(PluginError) as info:
        _opencv_model(name)
    assert str(info.value) == (f"plugin {name!r}: OpenCV's contrib module (cv2.bgsegm) is "
                               "missing: pip install opencv-contrib-python-headless")
    _opencv_model("mog2")  # the main-module models do not need it


def test_a_new_frame_size_is_refused(opencv):
    model = _opencv_model("mog2")
    model.update(np.full((8, 10, 3), 0.2, np.float32))
    with pytest.raises(SequenceError, match="plugin 'mog2': frame size 10x6 differs"):
        model.foreground(np.full((6, 10, 3), 0.2, np.float32))


def test_background_before_any_frame_is_refused(opencv):
    with pytest.raises(PluginError, match="before any frame"):
        _opencv_model("knn").background()


@pytest.fixture(scope="module")
def png_shot(tmp_path_factory):
    from walkswap.io import write_image

    shot = conformance_shot()
    root = tmp_path_factory.mktemp("opencv_cli")
    for number, frame in shot.frames:
        write_image(root / f"shot.{number:04d}.png", frame)
    return root


def test_cli_plate_with_mog2(opencv, png_shot, capsys):
    from walkswap.cli import main
    from walkswap.io import read_rgb

    out = png_shot / "plate.exr"
    rc = main(["plate", str(png_shot / "shot.####.png"), "--model", "mog2",
               "--option", "history=50", "-o", str(out), "-q"])
    assert rc == 0, capsys.readouterr().err
    plate = read_rgb(str(out))
    assert plate.shape == (90, 160, 3)
    assert plate_psnr(plate, conformance_shot().plate) >= 25.0


def test_cli_unknown_option_exits_2_naming_it(opencv, png_shot, capsys):
    from walkswap.cli import main

    rc = main(["plate", str(png_shot / "shot.####.png"), "--model", "mog2",
               "--option", "histroy=50", "-o", str(png_shot / "bad.exr"), "-q"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "plugin 'mog2': unknown option 'histroy'; did you mean 'history'?" in err
    assert not (png_shot / "bad.exr").exists()
