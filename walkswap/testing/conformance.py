"""Conformance suite: check a background-model or matcher plugin against walkswap's contract.

A plugin author runs it on their own class, before or after installing it::

    from walkswap.testing.conformance import check_background_model, check_matcher

    check_background_model(MyModel)                 # AssertionError naming plugin and check
    check_matcher(MyMatcher, options={"speed": 2})

Under pytest, one test per check (no pytest plugin needed)::

    import pytest
    from walkswap.testing.conformance import background_model_tests

    @pytest.mark.parametrize("name, check", background_model_tests(MyModel))
    def test_conformance(name, check):
        check()

Every check raises :class:`AssertionError` with a message that starts
``background model 'NAME', check 'CHECK':`` (or ``matcher ...``) and says what
is wrong.  The behaviour checks run on a small synthetic shot,
:func:`conformance_shot` (30 frames of 160 x 90 px from
:func:`walkswap.testing.synthetic_walker`); it is rendered once per process,
which takes a few seconds.

Background-model checks (:data:`BACKGROUND_MODEL_CHECKS`)
    ``protocol``
        :func:`walkswap.plugins.validate_plugin_class` passes; ``name``,
        ``api_version``, ``options`` (a dict of ``Option``), callable
        ``update``/``background`` (and ``begin_pass`` if present), and an
        instance's ``passes`` is a positive int.
    ``options``
        The class constructs with its defaults (and with ``options``); each
        option's default passes validation and constructs when given
        explicitly; an unknown option and an ill-typed value raise
        :class:`~walkswap.errors.PluginError` naming the option.
    ``plate``
        :func:`walkswap.background.build_plate` on the shot returns an
        (H, W, 3) float32 finite plate whose PSNR against the true clean plate
        over the whole frame (scene-linear, peak 1) is at least
        ``min_psnr_db``.
    ``streaming``
        The plate does not change when every frame is overwritten after the
        model has seen it (the model keeps no references to its frames).
    ``damaged_frames``
        NaN and infinite pixels in two frames give a finite plate, or a
        :class:`~walkswap.errors.WalkswapError` the model raises on purpose
        (not a crash, not a non-finite plate).
    ``frame_errors``
        A frame of the wrong size in mid-shot, and a 4-channel shot, make
        ``build_plate`` raise a :class:`~walkswap.errors.WalkswapError`, not
        a crash.

Matcher checks (:data:`MATCHER_CHECKS`)
    ``protocol``, ``options``
        As above, with ``fit`` (taking a ``progress`` keyword).
    ``fit``
        On the shot's true mattes with three frames blanked out: a
        :class:`~walkswap.match.base.MatchResult` that
        :func:`walkswap.match.track.check_result` accepts; finite parameter
        rows for every frame with a person; scores in [0, 1], 0 and a reason
        (non-empty text) for the blanked frames; stance values ``"left"``,
        ``"right"`` or None; ``gait`` with ``period_frames`` and
        ``footholds``; the problem's mattes left unchanged; the position along
        the walking line within ``max_position_error_m`` (median) of the
        truth and a mean score of at least ``min_mean_score`` over the frames
        with a person.
    ``no_person``
        A shot whose mattes are all empty gives score 0 and a reason for every
        frame, or a :class:`~walkswap.errors.MatchError`; not a crash.

Reference numbers on :func:`conformance_shot` (walkswap 0.1, OpenCV 5.1):
whole-frame plate PSNR histogram-mode 40.6 dB, median 37.8, OpenCV MOG2 34.8,
KNN about 35; GSOC, CNT and LSBP about 30 dB, which is what the first frame
alone scores (walker included; they need far more than 30 frames to learn).
The default ``min_psnr_db`` of 25 dB therefore catches gross mistakes (colour
not decoded, channels swapped, black or empty plates) rather than ranking
models; ``path_psnr_db`` (PSNR over the pixels the walker covers at some
time) is measured and returned, and bounded only when ``min_path_psnr_db`` is
given: histogram-mode 30.9, median 28.1, MOG2 25.1, KNN about 25.8, and
about 20.4 for GSOC, CNT, LSBP and for the first frame alone.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from walkswap.errors import MatchError, PluginError, WalkswapError

__all__ = [
    "BACKGROUND_MODEL_CHECKS",
    "MATCHER_CHECKS",
    "ConformanceShot",
    "conformance_shot",
    "background_model_tests",
    "matcher_tests",
    "check_background_model",
    "check_matcher",
    "plate_psnr",
]

#: Names of the background-model checks, in the order they run.
BACKGROUND_MODEL_CHECKS = ("protocol", "options", "plate", "streaming", "damaged_frames",
                           "frame_errors")
#: Names of the matcher checks, in the order they run.
MATCHER_CHECKS = ("protocol", "options", "fit", "no_person")

_UNKNOWN_OPTION = "conformance_no_such_option"
_BLANK = (7, 15, 22)          # list indices of the frames whose mattes are blanked


@dataclass(frozen=True, eq=False)
class ConformanceShot:
    """The rendered test shot and its ground truth (arrays are read-only).

    Attributes
    ----------
    frames : tuple of (int, (H, W, 3) float32 ndarray)
        ``(frame number, frame)`` in shot order, scene-linear with noise.
    plate : (H, W, 3) float32 ndarray
        The true clean plate.
    mattes : (N, H, W) bool ndarray
        The true mattes.
    frame_numbers : (N,) int ndarray
    params : (N, 9) ndarray
        True parameters (metres, degrees).
    setup : walkswap.camera.CameraSetup
    """

    frames: tuple
    plate: np.ndarray
    mattes: np.ndarray
    frame_numbers: np.ndarray
    params: np.ndarray
    setup: object

    @property
    def path(self) -> np.ndarray:
        """(H, W) bool: pixels the walker covers in at least one frame."""
        return self.mattes.any(axis=0)

    def stream(self, *, poison: bool = False) -> Callable:
        """A ``frames`` callable for ``build_plate`` yielding fresh copies.

        With ``poison``, each copy is overwritten (with 1.0) once the model
        has returned from ``update`` with it and asks for the next frame.
        """
        def frames():
            last = None
            for number, frame in self.frames:
                if poison and last is not None:
                    last.fill(1.0)
                last = frame.copy()
                yield number, last
            if poison and last is not None:
                last.fill(1.0)
        return frames


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@functools.lru_cache(maxsize=1)
def conformance_shot() -> ConformanceShot:
    """The suite's test shot: ``synthetic_walker(n_frames=30, width=160, height=90, seed=0)``.

    Rendered once per process (a few seconds); later calls return the same
    object.
    """
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=30, width=160, height=90, seed=0)
    try:
        frames = tuple((int(n), _readonly(np.asarray(f, dtype=np.float32)))
                       for n, f in shot.frames())
        numbers = np.array([n for n, _ in frames])
        mattes = np.stack([shot.true_matte(n) for n in numbers])
        plate = np.asarray(shot.plate, dtype=np.float32)
    finally:
        shot.close()
    return ConformanceShot(frames=frames, plate=_readonly(plate), mattes=_readonly(mattes),
                           frame_numbers=_readonly(numbers),
                           params=_readonly(np.array(shot.params, dtype=float)),
                           setup=shot.setup)


def plate_psnr(plate, truth, mask=None) -> float:
    """PSNR in dB of ``plate`` against ``truth``, scene-linear with peak 1.

    Parameters
    ----------
    plate, truth : (H, W, 3) array_like
    mask : (H, W) bool array_like, optional
        Only these pixels.
    """
    a = np.asarray(plate, dtype=np.float64)
    b = np.asarray(truth, dtype=np.float64)
    if mask is not None:
        a, b = a[np.asarray(mask)], b[np.asarray(mask)]
    mse = float(np.mean((a - b) ** 2))
    return math.inf if mse == 0 else 10.0 * math.log10(1.0 / mse)


# ---------------------------------------------------------------------------
# shared pieces

class _Suite:
    kind = ""          # "background" or "matcher"
    label = ""         # "background model" or "matcher"
    checks: tuple = ()

    def __init__(self, cls, options):
        self.cls = cls
        self.name = getattr(cls, "name", None) or getattr(cls, "__name__", repr(cls))
        self.options = dict(options or {})
        self.measurements: dict = {}

    def fail(self, check: str, message: str):
        raise AssertionError(f"{self.label} {self.name!r}, check {check!r}: {message}")

    def expect(self, ok, check: str, message: str):
        if not ok:
            self.fail(check, message)

    def construct(self, check: str, **options):
        try:
            return self.cls(**options)
        except Exception as exc:
            self.fail(check, f"{self.name}(**{options!r}) raised {type(exc).__name__}: {exc}")

    def tests(self) -> list:
        return [(check, getattr(self, f"check_{check}")) for check in self.checks]

    def run_all(self) -> dict:
        for _, check in self.tests():
            check()
        return dict(self.measurements)

    # -- protocol ---------------------------------------------------------
    def _check_members(self, methods):
        from walkswap.plugins import validate_plugin_class

        check = "protocol"
        try:
            validate_plugin_class(self.kind, self.cls, self.name)
        except PluginError as exc:
            self.fail(check, exc.message)
        opts = getattr(self.cls, "options", None)
        self.expect(isinstance(opts, dict), check,
                    f"class attribute 'options' must be a dict, got {type(opts).__name__}")
        for key, opt in opts.items():
            self.expect(isinstance(key, str) and key, check,
                        f"option names must be non-empty str, got {key!r}")
            self.expect(_is_option(opt), check,
                        f"option {key!r} must be a walkswap.options.Option, got "
                        f"{type(opt).__name__}")
        for method in methods:
            self.expect(callable(getattr(self.cls, method, None)), check,
                        f"method {method}() is missing or not callable")

    # -- options ----------------------------------------------------------
    def check_options(self):
        check = "options"
        opts = getattr(self.cls, "options", {}) or {}
        self.construct(check)
        if self.options:
            self.construct(check, **self.options)
        for key, opt in opts.items():
            problem = _default_problem(self.cls, self.name, key, opt)
            self.expect(problem is None, check, f"the default of option {key!r} "
                        f"({opt.default!r}) does not pass validation: {problem}")
            self.construct(check, **{key: opt.default})
        try:
            self.cls(**{_UNKNOWN_OPTION: 1})
        except PluginError as exc:
            self.expect(_UNKNOWN_OPTION in exc.message, check,
                        f"the PluginError for an unknown option must name it; got {exc}")
            self.expect(exc.plugin == self.name or self.name in exc.message, check,
                        f"the PluginError for an unknown option must name the plugin "
                        f"(plugin={self.name!r}); got {exc}")
        except Exception as exc:
            self.fail(check, f"an unknown option must raise walkswap.errors.PluginError, "
                      f"got {type(exc).__name__}: {exc}")
        else:
            self.fail(check, f"an unknown option ({_UNKNOWN_OPTION}=1) was accepted; "
                      f"validate with walkswap.options.validate_options")
        for key, opt in opts.items():
            bad = _ill_typed(opt)
            if bad is _NO_VALUE:
                continue
            try:
                self.cls(**{key: bad})
            except PluginError as exc:
                self.expect(key in exc.message, check,
                            f"the PluginError for option {key!r}={bad!r} must name the "
                            f"option; got {exc}")
            except Exception as exc:
                self.fail(check, f"option {key!r}={bad!r} (wrong type) must raise "
                          f"PluginError, got {type(exc).__name__}: {exc}")
            else:
                self.fail(check, f"option {key!r} (type {opt.type.__name__}) accepted the "
                          f"ill-typed value {bad!r}")


def _is_option(opt) -> bool:
    from walkswap.background.base import Option as LegacyOption
    from walkswap.options import Option

    return isinstance(opt, (Option, LegacyOption))


def _default_problem(cls, name, key, opt):
    """Why the declared default of ``opt`` fails its own validation, or None."""
    from walkswap.options import Option

    try:
        if isinstance(opt, Option):
            if opt.default is None:
                return None
            opt.convert(opt.default, plugin=name, name=key)
        else:  # walkswap.background.Option, the built-ins' older variant
            from walkswap.background.base import validate_options

            validate_options(cls, {key: opt.default}, name)
    except PluginError as exc:
        return exc.message
    return None


_NO_VALUE = object()


def _ill_typed(opt):
    """A value of the wrong type for ``opt``, or _NO_VALUE."""
    kind = getattr(opt, "type", None)
    if kind in (int, float):
        return "not-a-number"
    if kind is bool:
        return "maybe"
    if kind is str:
        return 12345
    return _NO_VALUE


def _is_crash(exc: BaseException) -> bool:
    """A WalkswapError that only wraps a plugin's unexpected exception."""
    cause = exc.__cause__
    return cause is not None and not isinstance(cause, WalkswapError)


# ---------------------------------------------------------------------------
# background models

class _BackgroundSuite(_Suite):
    kind = "background"
    label = "background model"
    checks = BACKGROUND_MODEL_CHECKS

    def __init__(self, cls, options, min_psnr_db, min_path_psnr_db):
        super().__init__(cls, options)
        self.min_psnr_db = float(min_psnr_db)
        self.min_path_psnr_db = None if min_path_psnr_db is None else float(min_path_psnr_db)

    def check_protocol(self):
        self._check_members(("update", "background"))
        if hasattr(self.cls, "begin_pass"):
            self.expect(callable(self.cls.begin_pass), "protocol",
                        "'begin_pass' must be a method")
        model = self.construct("protocol", **self.options)
        passes = getattr(model, "passes", 1)
        self.expect(isinstance(passes, (int, np.integer)) and not isinstance(passes, bool)
                    and passes >= 1, "protocol",
                    f"'passes' must be a positive int, got {passes!r}")

    def _plate(self, check, frames, *, what):
        from walkswap.background import build_plate

        model = self.construct(check, **self.options)
        try:
            return build_plate(model, frames)
        except WalkswapError as exc:
            self.fail(check, f"build_plate on {what} failed: {exc}")

    def check_plate(self):
        check = "plate"
        shot = conformance_shot()
        plate = self._plate(check, shot.stream(), what="the conformance shot")
        self.expect(plate.shape == shot.plate.shape, check,
                    f"plate shape {plate.shape}, expected {shot.plate.shape}")
        self.expect(plate.dtype == np.float32, check, f"plate dtype {plate.dtype}, "
                    "expected float32")
        self.expect(np.all(np.isfinite(plate)), check, "plate has non-finite values")
        psnr = plate_psnr(plate, shot.plate)
        path = plate_psnr(plate, shot.plate, shot.path)
        self.measurements.update(psnr_db=psnr, path_psnr_db=path)
        self.expect(psnr >= self.min_psnr_db, check,
                    f"plate PSNR {psnr:.1f} dB over the frame against the true clean plate, "
                    f"expected >= {self.min_psnr_db:.1f} dB (is the plate scene-linear RGB?)")
        if self.min_path_psnr_db is not None:
            self.expect(path >= self.min_path_psnr_db, check,
                        f"plate PSNR {path:.1f} dB over the walker's path, expected "
                        f">= {self.min_path_psnr_db:.1f} dB")

    def check_streaming(self):
        check = "streaming"
        shot = conformance_shot()
        plate = self._plate(check, shot.stream(poison=True),
                            what="frames overwritten after use")
        psnr = plate_psnr(plate, shot.plate)
        self.expect(np.all(np.isfinite(plate)) and psnr >= self.min_psnr_db, check,
                    f"when each frame is overwritten after update() returns, the plate's PSNR "
                    f"drops to {psnr:.1f} dB: the model keeps references to the frames it is "
                    f"given (keep bounded state, copy what you need)")

    def check_damaged_frames(self):
        from walkswap.background import build_plate

        check = "damaged_frames"
        shot = conformance_shot()
        base = shot.stream()

        def frames():
            for i, (number, frame) in enumerate(base()):
                if i == 4:
                    frame[10:14, 20:30] = np.nan
                elif i == 11:
                    frame[40, 50] = np.inf
                    frame[41, 50] = -np.inf
                    frame[60:62, 5:9, 1] = np.nan
                yield number, frame

        model = self.construct(check, **self.options)
        try:
            plate = build_plate(model, frames)
        except WalkswapError as exc:
            if _is_crash(exc):
                self.fail(check, f"NaN/inf pixels crashed the model: {exc}")
            if isinstance(exc, PluginError) and exc.message.startswith("background() returned"):
                self.fail(check, f"NaN/inf pixels in a frame break the plate: {exc.message} "
                          "(the plate must be finite: skip or replace such samples)")
            self.measurements["damaged_frames"] = f"refused: {exc}"
            return
        self.measurements["damaged_frames"] = "finite plate"
        self.expect(np.all(np.isfinite(plate)), check, "non-finite plate")

    def check_frame_errors(self):
        from walkswap.background import build_plate

        check = "frame_errors"
        shot = conformance_shot()
        h, w, _ = shot.plate.shape

        def resized():
            for i, (number, frame) in enumerate(shot.stream()()):
                yield number, (frame[: h - 2] if i == 5 else frame)

        def four_channels():
            for number, frame in shot.stream()():
                yield number, np.concatenate([frame, np.ones((h, w, 1), np.float32)], axis=2)

        for what, frames in (("a frame of another size in mid-shot", resized),
                             ("an (H, W, 4) shot", four_channels)):
            model = self.construct(check, **self.options)
            try:
                build_plate(model, frames)
            except WalkswapError as exc:
                self.expect(not _is_crash(exc), check,
                            f"{what} crashed the model instead of a clear error: {exc}")
            except Exception as exc:
                self.fail(check, f"{what}: build_plate raised {type(exc).__name__}: {exc}, "
                          f"expected a walkswap.errors.WalkswapError")
            else:
                self.fail(check, f"{what} was accepted; expected a WalkswapError")


def background_model_tests(cls, *, options: dict | None = None, min_psnr_db: float = 25.0,
                           min_path_psnr_db: float | None = None) -> list:
    """The background-model checks as ``(name, callable)`` pairs, for pytest.

    Parameters
    ----------
    cls : type
        The plugin class (not an instance).
    options : dict, optional
        Options to construct it with in the behaviour checks (default: its
        defaults).
    min_psnr_db : float
        Lowest acceptable whole-frame PSNR of the plate (dB, linear, peak 1).
    min_path_psnr_db : float, optional
        Lowest acceptable PSNR over the walker's path; not checked by default.

    Returns
    -------
    list of (str, callable)
        One entry per name in :data:`BACKGROUND_MODEL_CHECKS`; each callable
        takes no arguments and raises AssertionError on failure.
    """
    return _BackgroundSuite(cls, options, min_psnr_db, min_path_psnr_db).tests()


def check_background_model(cls, *, options: dict | None = None, min_psnr_db: float = 25.0,
                           min_path_psnr_db: float | None = None) -> dict:
    """Run every background-model check on ``cls``.

    Parameters are those of :func:`background_model_tests`.

    Returns
    -------
    dict
        Measurements: ``psnr_db`` and ``path_psnr_db`` (float, dB) and
        ``damaged_frames`` (what the model did with NaN/inf pixels).

    Raises
    ------
    AssertionError
        At the first failed check, naming the plugin and the check.
    """
    return _BackgroundSuite(cls, options, min_psnr_db, min_path_psnr_db).run_all()


# ---------------------------------------------------------------------------
# matchers

class _MatcherSuite(_Suite):
    kind = "matcher"
    label = "matcher"
    checks = MATCHER_CHECKS

    def __init__(self, cls, options, max_position_error_m, min_mean_score):
        super().__init__(cls, options)
        self.max_position_error_m = float(max_position_error_m)
        self.min_mean_score = float(min_mean_score)

    def check_protocol(self):
        self._check_members(("fit",))
        try:
            sig = inspect.signature(self.cls.fit)
        except (TypeError, ValueError):
            return
        params = sig.parameters
        takes = "progress" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())
        self.expect(takes, "protocol", "fit() must take a keyword argument 'progress'")
        self.construct("protocol", **self.options)

    def _fit(self, check, mattes):
        from walkswap.match.base import MatchProblem

        shot = conformance_shot()
        problem = MatchProblem(frames=shot.frame_numbers.copy(), mattes=mattes,
                               setup=shot.setup)
        matcher = self.construct(check, **self.options)
        calls = []
        try:
            result = matcher.fit(problem, progress=lambda *a: calls.append(a))
        except MatchError:
            raise
        except Exception as exc:
            what = "no person" if not mattes.any() else "three blanked frames"
            self.fail(check, f"fit() on the conformance shot ({what}) raised "
                      f"{type(exc).__name__}: {exc}; a frame that cannot be fitted is data "
                      f"(NaN parameters, score 0 and a reason), raise MatchError only when "
                      f"the matcher cannot run at all")
        return problem, result, calls

    def _check_result(self, check, result, n):
        from walkswap.match.base import MatchResult
        from walkswap.match.track import check_result

        self.expect(isinstance(result, MatchResult), check,
                    f"fit() returned {type(result).__name__}, expected MatchResult")
        try:
            check_result(result, n, self.name)
        except PluginError as exc:
            self.fail(check, exc.message)
        scores = np.asarray(result.scores, dtype=float)
        self.expect(np.all((scores >= 0) & (scores <= 1)), check,
                    f"scores must lie in [0, 1], got {scores.min():.3g}..{scores.max():.3g}")
        bad = [s for s in result.stance if s not in ("left", "right", None)]
        self.expect(not bad, check, f"stance values must be 'left', 'right' or None, got {bad[:3]}")
        gait = result.gait
        self.expect(isinstance(gait, dict) and "period_frames" in gait
                    and isinstance(gait.get("footholds"), list), check,
                    "gait must be a dict with 'period_frames' and a list 'footholds'")
        self.expect(isinstance(result.evaluations, (int, np.integer))
                    and result.evaluations >= 0, check,
                    f"evaluations must be an int >= 0, got {result.evaluations!r}")
        self.expect(isinstance(result.summary, dict), check, "summary must be a dict")
        return np.asarray(result.params, dtype=float), scores

    def check_fit(self):
        check = "fit"
        shot = conformance_shot()
        mattes = shot.mattes.copy()
        mattes[list(_BLANK)] = False
        before = mattes.copy()
        try:
            problem, result, _ = self._fit(check, mattes)
        except MatchError as exc:
            self.fail(check, f"fit() raised MatchError on a shot with a person: {exc}")
        n = len(shot.frame_numbers)
        params, scores = self._check_result(check, result, n)
        self.expect(np.array_equal(problem.mattes, before), check,
                    "fit() changed the problem's mattes in place")
        person = np.ones(n, bool)
        person[list(_BLANK)] = False
        rows = np.all(np.isfinite(params), axis=1)
        missing = [int(f) for f in shot.frame_numbers[person & ~rows]]
        self.expect(not missing, check, f"frames with a person have non-finite parameters: "
                    f"{missing[:5]}")
        for i in _BLANK:
            frame = int(shot.frame_numbers[i])
            reason = result.reasons[i]
            self.expect(isinstance(reason, str) and reason.strip(), check,
                        f"frame {frame} has no person (empty matte) but no reason, got {reason!r}")
            self.expect(scores[i] == 0, check, f"frame {frame} has no person but score "
                        f"{scores[i]:.3g}, expected 0")
        err = float(np.median(np.abs(params[person, 0] - shot.params[person, 0])))
        mean_score = float(np.mean(scores[person]))
        self.measurements.update(position_error_m=err, mean_score=mean_score)
        self.expect(err <= self.max_position_error_m, check,
                    f"median position error {err:.3f} m along the walking line, expected "
                    f"<= {self.max_position_error_m} m (params[:, 0] is metres from walk.origin)")
        self.expect(mean_score >= self.min_mean_score, check,
                    f"mean score {mean_score:.2f} over the frames with a person, expected "
                    f">= {self.min_mean_score}")

    def check_no_person(self):
        check = "no_person"
        shot = conformance_shot()
        n = len(shot.frame_numbers)
        try:
            _, result, _ = self._fit(check, np.zeros_like(shot.mattes))
        except MatchError as exc:
            self.measurements["no_person"] = f"MatchError: {exc}"
            return
        _, scores = self._check_result(check, result, n)
        self.expect(np.all(scores == 0), check, "a shot with no person must score 0 everywhere")
        missing = [int(shot.frame_numbers[i]) for i, r in enumerate(result.reasons)
                   if not (isinstance(r, str) and r.strip())]
        self.expect(not missing, check, f"frames without a person need a reason, missing for "
                    f"{missing[:5]}")
        self.measurements["no_person"] = "scores 0 with reasons"


def matcher_tests(cls, *, options: dict | None = None, max_position_error_m: float = 0.25,
                  min_mean_score: float = 0.3) -> list:
    """The matcher checks as ``(name, callable)`` pairs, for pytest.

    Parameters
    ----------
    cls : type
        The plugin class.
    options : dict, optional
        Options for the behaviour checks (default: its defaults).
    max_position_error_m : float
        Largest acceptable median error of the position along the walking
        line (m).  walkswap's matchers reach about 0.01 m on this shot.
    min_mean_score : float
        Lowest acceptable mean score over the frames with a person.
        walkswap's matchers reach about 0.8.

    Returns
    -------
    list of (str, callable)
        One entry per name in :data:`MATCHER_CHECKS`.
    """
    return _MatcherSuite(cls, options, max_position_error_m, min_mean_score).tests()


def check_matcher(cls, *, options: dict | None = None, max_position_error_m: float = 0.25,
                  min_mean_score: float = 0.3) -> dict:
    """Run every matcher check on ``cls``.

    Parameters are those of :func:`matcher_tests`.

    Returns
    -------
    dict
        Measurements: ``position_error_m``, ``mean_score`` and ``no_person``.

    Raises
    ------
    AssertionError
        At the first failed check, naming the plugin and the check.
    """
    return _MatcherSuite(cls, options, max_position_error_m, min_mean_score).run_all()
