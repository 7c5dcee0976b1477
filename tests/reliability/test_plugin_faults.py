"""Faulty plugins cannot corrupt a run (issue 7, item 5).

A background model or matcher that raises in mid-sequence, returns the
wrong shape, NaN or infinite values, or a malformed result is stopped with
one ``walkswap: error:`` line that names the plugin (its entry-point name
and distribution), the frame where there is one, and the problem; exit
status 2, no traceback, no output file for the failing step, and the
outputs of earlier steps left as they were.  With ``walkswap run`` the
finished stages stay on disk and in the manifest, and a rerun after the
job is fixed continues from the failed stage.

The faulty plugins are a fake distribution, ``fakeplug-faulty 0.3``,
installed on ``sys.path`` for each test (the ``fake_plugins`` fixture of
``tests/conftest.py``); every one of them is a correct plugin
(``fake-mean``, ``fake-ok``, both shown to work) with one fault added.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from walkswap.cli import main
from walkswap.errors import PluginError
from walkswap.io.atomic import TMP_MARK

from cli_checks import user_error

N_FRAMES = 12
FIRST = 1001
DIST = "fakeplug-faulty 0.3"

FAULTY = '''
import numpy as np

from walkswap.errors import InputError
from walkswap.match.base import MatchResult


class MeanBackground:
    """A correct streaming mean plate; subclasses add one fault each."""

    name = "fake-mean"
    api_version = 1
    options = {}
    passes = 1

    def __init__(self, **options):
        self.total, self.count = None, 0

    def update(self, frame):
        self.count += 1
        self.total = frame.astype(np.float64) if self.total is None else self.total + frame
        self.fault_at(self.count)

    def fault_at(self, count):
        pass

    def background(self):
        return (self.total / self.count).astype(np.float32)


class RaisesOnFifth(MeanBackground):
    name = "bg-raises"

    def fault_at(self, count):
        if count == 5:
            {}["no such key"]          # a plugin bug: KeyError in mid-sequence


class OwnErrorOnSeventh(MeanBackground):
    name = "bg-own-error"

    def fault_at(self, count):
        if count == 7:
            raise InputError("lens table exhausted")     # the plugin's own message


class WrongShape(MeanBackground):
    name = "bg-shape"

    def background(self):
        return super().background()[:, :, 0]


class NaNPlate(MeanBackground):
    name = "bg-nan"

    def background(self):
        plate = super().background()
        plate[7, 9, 1] = np.nan
        plate[8, 9] = np.inf
        return plate


class IntegerPlate(MeanBackground):
    name = "bg-int"

    def background(self):
        return (super().background() * 255).astype(np.uint8)


class NoPlate(MeanBackground):
    name = "bg-none"

    def background(self):
        return None


class BadInit(MeanBackground):
    name = "bg-init"

    def __init__(self, **options):
        raise TypeError("__init__() missing 1 required argument: 'lut'")


class OkMatcher:
    """A correct (if crude) matcher: standing still, 0.5 m right of the start."""

    name = "fake-ok"
    api_version = 1
    options = {}

    def __init__(self, **options):
        self.config = {}

    def fit(self, problem, *, progress=None):
        n = len(problem.frames)
        params = np.zeros((n, 9))
        params[:, 0] = 0.5
        result = dict(params=params, scores=np.full(n, 0.5), reasons=(None,) * n,
                      stance=("left",) * n, gait={"period_frames": None, "footholds": []},
                      evaluations=n, summary={})
        self.fault(result, problem)
        return MatchResult(**result)

    def fault(self, result, problem):
        pass


class Raises(OkMatcher):
    name = "m-raises"

    def fault(self, result, problem):
        raise ZeroDivisionError("division by zero in the gait model")


class ShortResult(OkMatcher):
    name = "m-short"

    def fault(self, result, problem):
        result["params"] = result["params"][:-1]


class NamedParams(OkMatcher):
    name = "m-names"

    def fault(self, result, problem):
        p = result["params"]
        result["params"] = {"x": p[:, 0], "shoulder_l": p[:, 1]}


class NaNOnFifth(OkMatcher):
    name = "m-nan"

    def fault(self, result, problem):
        result["params"][4, 7] = np.nan         # score stays 0.5: not an unfitted frame


class InfOnSeventh(OkMatcher):
    name = "m-inf"

    def fault(self, result, problem):
        result["params"][6, 0] = np.inf


class ScoreOnThird(OkMatcher):
    name = "m-score"

    def fault(self, result, problem):
        result["scores"][2] = 1.5


class BadStance(OkMatcher):
    name = "m-stance"

    def fault(self, result, problem):
        result["stance"] = ("left",) * 8 + ("both",) + ("left",) * (len(problem.frames) - 9)


class BadFoothold(OkMatcher):
    name = "m-gait"

    def fault(self, result, problem):
        result["gait"] = {"period_frames": 20.0,
                          "footholds": [{"foot": "left", "frame_on": 1001, "frame_off": 1004,
                                         "position": [0.1, float("nan"), 0.0]}]}


class Unwritable(OkMatcher):
    name = "m-json"

    def fault(self, result, problem):
        result["summary"] = {"debug": object()}


class WritesMattes(OkMatcher):
    name = "m-writes"

    def fault(self, result, problem):
        problem.mattes[3] = True                # would corrupt the caller's mattes
'''

BACKGROUNDS = {"fake-mean": "MeanBackground", "bg-raises": "RaisesOnFifth",
               "bg-own-error": "OwnErrorOnSeventh", "bg-shape": "WrongShape",
               "bg-nan": "NaNPlate", "bg-int": "IntegerPlate", "bg-none": "NoPlate",
               "bg-init": "BadInit"}
MATCHERS = {"fake-ok": "OkMatcher", "m-raises": "Raises", "m-short": "ShortResult",
            "m-names": "NamedParams", "m-nan": "NaNOnFifth", "m-inf": "InfOnSeventh",
            "m-score": "ScoreOnThird", "m-stance": "BadStance", "m-gait": "BadFoothold",
            "m-json": "Unwritable", "m-writes": "WritesMattes"}


@pytest.fixture
def faulty(fake_plugins):
    fake_plugins("fakeplug-faulty", "0.3",
                 {"walkswap.background_models": {k: f"fakeplug_faulty:{v}"
                                                 for k, v in BACKGROUNDS.items()},
                  "walkswap.matchers": {k: f"fakeplug_faulty:{v}" for k, v in MATCHERS.items()}},
                 "fakeplug_faulty", FAULTY)


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    """A 12-frame 160 x 120 synthetic shot (frames 1001-1012) with its camera file."""
    from walkswap.testing import synthetic_walker

    root = tmp_path_factory.mktemp("faults")
    synthetic_walker(n_frames=N_FRAMES, width=160, height=120, seed=5).write(
        str(root / "shot"), fmt="png")
    return root / "shot"


@pytest.fixture(scope="module")
def mattes(shot, tmp_path_factory):
    """Plate and mattes of ``shot`` made by the built-in model (earlier outputs)."""
    out = tmp_path_factory.mktemp("earlier")
    frames = str(shot / "frames" / "shot.####.png")
    assert main(["plate", frames, "-o", str(out / "plate.exr"), "-q"]) == 0
    assert main(["matte", frames, "--plate", str(out / "plate.exr"),
                 "-o", str(out / "matte" / "matte.####.png"), "-q"]) == 0
    return out


def _files(folder: Path) -> dict:
    """Every file under ``folder`` -> its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _no_output(path: Path) -> None:
    assert not path.exists(), f"{path} was written"
    if path.parent.is_dir():
        left = [p for p in os.listdir(path.parent) if TMP_MARK in p]
        assert not left, f"temporary files left: {left}"


# -- background models through `walkswap plate` ---------------------------------

def _plate(shot, out, model, *extra):
    return main(["plate", str(shot / "frames" / "shot.####.png"), "--model", model,
                 "-o", str(out), "-q", *extra])


def test_the_fault_free_model_makes_the_mean_plate(faulty, shot, tmp_path):
    from walkswap.io import open_sequence, read_rgb

    out = tmp_path / "plate.exr"
    assert _plate(shot, out, "fake-mean") == 0
    seq = open_sequence(str(shot / "frames" / "shot.####.png"))
    mean = np.mean([img for _, img in seq], axis=0)
    np.testing.assert_allclose(read_rgb(str(out)), mean, atol=2e-3)   # EXR half float


@pytest.mark.parametrize("model, expected", [
    ("bg-raises", ["frame 1005", "update failed: KeyError: 'no such key'",
                   "fakeplug_faulty.py:", DIST]),
    ("bg-own-error", ["frame 1007", "lens table exhausted"]),
    ("bg-shape", ["background() returned shape (120, 160), expected (120, 160, 3)", DIST]),
    ("bg-nan", ["background() returned 4 non-finite values (NaN and infinite; the first "
                "at x=9, y=7)", DIST]),
    ("bg-int", ["background() returned dtype uint8, expected float32", DIST]),
    ("bg-none", ["background() returned NoneType", DIST]),
    ("bg-init", ["__init__() failed: TypeError: __init__() missing 1 required argument",
                 DIST]),
])
def test_faulty_background_model_is_stopped_and_named(faulty, shot, tmp_path, capsys,
                                                      model, expected):
    out = tmp_path / "out" / "plate.exr"
    out.parent.mkdir()
    line = user_error(_plate(shot, out, model), capsys, f"plugin '{model}'", *expected)
    _no_output(out)
    if model != "bg-own-error":      # its own message passes through unchanged
        assert line.count(DIST) == 1


def test_a_failed_plate_leaves_the_previous_plate_as_it_was(faulty, shot, tmp_path, capsys):
    out = tmp_path / "plate.exr"
    assert _plate(shot, out, "fake-mean") == 0
    before = out.read_bytes()
    user_error(_plate(shot, out, "bg-nan"), capsys, "plugin 'bg-nan'")
    assert out.read_bytes() == before
    assert not [p for p in os.listdir(tmp_path) if TMP_MARK in p]


def test_debug_shows_the_plugins_own_exception_as_the_cause(faulty, shot, tmp_path):
    with pytest.raises(PluginError) as info:
        _plate(shot, tmp_path / "plate.exr", "bg-raises", "--debug")
    assert info.value.plugin == "bg-raises" and info.value.frame == 1005
    assert isinstance(info.value.__cause__, KeyError)
    assert not (tmp_path / "plate.exr").exists()


# -- matchers through `walkswap track` ------------------------------------------

def _track(shot, mattes, out, matcher, *extra):
    return main(["track", str(shot / "frames" / "shot.####.png"),
                 "--matte", str(mattes / "matte" / "matte.####.png"),
                 "--camera", str(shot / "camera.yaml"), "--matcher", matcher,
                 "-o", str(out), "-q", *extra])


def test_the_fault_free_matcher_writes_its_track(faulty, shot, mattes, tmp_path):
    from walkswap.tracks import read_tracks

    out = tmp_path / "tracks.json"
    assert _track(shot, mattes, out, "fake-ok") == 0
    track = read_tracks(str(out))
    np.testing.assert_allclose(track.params[:, 0], 0.5)
    np.testing.assert_allclose(track.scores, 0.5)
    assert list(track.frames) == list(range(FIRST, FIRST + N_FRAMES))


@pytest.mark.parametrize("matcher, expected", [
    ("m-raises", ["fit() failed: ZeroDivisionError: division by zero in the gait model",
                  "fakeplug_faulty.py:"]),
    ("m-short", ["fit() returned parameters for 11 frames, the shot has 12"]),
    ("m-names", ["fit() returned parameters by name (unknown name(s) 'x'; missing position, "
                 "shoulder_r"]),
    ("m-nan", ["frame 1005", "fit() returned NaN knee_l with score 0.5"]),
    ("m-inf", ["frame 1007", "fit() returned an infinite position (inf)"]),
    ("m-score", ["frame 1003", "fit() returned score 1.5, outside [0, 1]"]),
    ("m-stance", ["frame 1009", "fit() returned stance 'both'"]),
    ("m-gait", ["gait.footholds[0].position [0.1, nan, 0.0]"]),
    ("m-json", ["fit() returned a result that makes no valid tracks file",
                "cannot be written as JSON"]),
    ("m-writes", ["fit() failed: ValueError: assignment destination is read-only"]),
])
def test_faulty_matcher_is_stopped_and_named(faulty, shot, mattes, tmp_path, capsys,
                                             matcher, expected):
    before = _files(mattes)
    out = tmp_path / "out" / "tracks.json"
    out.parent.mkdir()
    line = user_error(_track(shot, mattes, out, matcher, "--qc", str(tmp_path / "qc")),
                     capsys, f"plugin '{matcher}'", DIST, *expected)
    assert line.count(DIST) == 1
    _no_output(out)
    assert not (tmp_path / "qc").exists()
    assert _files(mattes) == before            # the earlier outputs, byte for byte


def test_matcher_faults_are_checked_by_check_result_with_plate_frames():
    from walkswap.match.base import MatchResult
    from walkswap.match.track import check_result

    n = 4
    good = dict(params=np.zeros((n, 9)), scores=np.full(n, 0.5), reasons=(None,) * n,
                stance=(None,) * n)
    check_result(MatchResult(**good), n, "hand", frames=[10, 20, 30, 40])
    # NaN parameters with score 0 are an unfitted frame: data, not a fault
    params = np.zeros((n, 9))
    params[1] = np.nan
    unfitted = dict(good, params=params, scores=np.array([0.5, 0.0, 0.5, 0.5]))
    check_result(MatchResult(**unfitted), n, "hand", frames=[10, 20, 30, 40])
    bad = dict(good, scores=np.array([0.5, 0.5, np.nan, 0.5]))
    with pytest.raises(PluginError, match=r"^plugin 'hand' frame 30: fit\(\) returned score "
                                          r"nan, outside \[0, 1\]$"):
        check_result(MatchResult(**bad), n, "hand", frames=[10, 20, 30, 40])
    with pytest.raises(PluginError, match=r"frame 2: fit\(\) returned score -0.25"):
        check_result(MatchResult(**dict(good, scores=np.array([0.5, 0.5, -0.25, 0.5]))),
                     n, "hand")
    with pytest.raises(PluginError, match=r"returned 3 reasons for 4 frames"):
        check_result(MatchResult(**dict(good, reasons=(None,) * 3)), n, "hand")
    with pytest.raises(PluginError, match=r"returned dict, expected a MatchResult"):
        check_result(good, n, "hand")


# -- `walkswap run`: a failing track stage keeps plate and matte ----------------

def _job(path: Path, shot: Path, out: Path, matcher: str) -> Path:
    from walkswap.avatar import default_rig_path as default_avatar_path

    path.write_text(f"""\
input:
  pattern: {shot / 'frames' / 'shot.####.png'}
camera:
  file: {shot / 'camera.yaml'}
matcher:
  name: {matcher}
avatar:
  rig: {default_avatar_path()}
occlusion:
  mode: none
output:
  dir: {out}
  formats: [png]
""")
    return path


def test_run_keeps_earlier_stages_and_resumes_from_the_failed_one(faulty, shot, tmp_path,
                                                                  capsys):
    from walkswap.pipeline import MANIFEST_NAME

    out = tmp_path / "out"
    job = _job(tmp_path / "job.yaml", shot, out, "m-nan")
    user_error(main(["run", str(job), "-q"]), capsys, "plugin 'm-nan'", "frame 1005", DIST)
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert sorted(manifest["stages"]) == ["matte", "plate"]
    kept = {}
    for stage in ("plate", "matte"):
        for rel in manifest["stages"][stage]["outputs"]:
            assert (out / rel).is_file(), rel
            kept[rel] = (out / rel).stat().st_mtime_ns
    assert len(kept) == 1 + N_FRAMES
    for name in ("tracks.json", "tracks.bvh"):
        _no_output(out / name)
    assert not any(TMP_MARK in p.name for p in out.rglob("*"))

    # fix the job: the rerun starts at the track stage
    _job(job, shot, out, "fake-ok")
    assert main(["run", str(job), "-q"]) == 0, capsys.readouterr().err
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert set(manifest["stages"]) >= {"plate", "matte", "track", "composite"}
    assert {rel: (out / rel).stat().st_mtime_ns for rel in kept} == kept   # not redone
    from walkswap.tracks import read_tracks

    np.testing.assert_allclose(read_tracks(str(out / "tracks.json")).params[:, 0], 0.5)


BAD_PASSES = '''
class PropertyPasses:
    name = "bg-passes"
    api_version = 1
    options = {}

    @property
    def passes(self):
        return 2

    def update(self, frame):
        pass

    def background(self):
        return None
'''


def test_a_class_level_passes_that_is_not_a_positive_int_is_refused_at_load(fake_plugins,
                                                                            shot, tmp_path,
                                                                            capsys):
    # The command line sizes its progress bar from the class: a property
    # there used to end `walkswap plate` with a traceback.
    fake_plugins("fakeplug-passes", "0.1",
                 {"walkswap.background_models": {"bg-passes": "fakeplug_passes:PropertyPasses"}},
                 "fakeplug_passes", BAD_PASSES)
    out = tmp_path / "plate.exr"
    user_error(_plate(shot, out, "bg-passes"), capsys,
              "plugin 'bg-passes': class attribute 'passes' must be a positive integer, "
              "got <property")
    _no_output(out)
