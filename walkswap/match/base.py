"""The matcher contract and the problem a matcher solves.

A matcher plugin (entry-point group ``walkswap.matchers``) is a class with

- ``name: str`` and ``api_version: int`` (this walkswap drives API 1),
- ``options: dict[str, Option]`` — its documented options with defaults,
- ``__init__(self, **options)`` — validated options,
- ``fit(self, problem: MatchProblem, *, progress=None) -> MatchResult``.

``fit`` gets every matte of the shot at once (whole-sequence matching) and
returns the nine parameters per frame.  ``progress``, when given, is called as
``progress(done, total)`` with counts of the matcher's own units of work.  A frame that cannot be fitted is
data — NaN parameters, score 0 and a reason — not an exception.

walkswap (:func:`walkswap.match.track.fit_track`) hands ``fit`` read-only
views of the frames and mattes and a copy of the set-up, and checks what it
returns (:func:`walkswap.match.track.check_result`) before anything is
written; a matcher that raises or returns a malformed result is stopped
with a :class:`~walkswap.errors.PluginError` naming it and the first bad frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, ClassVar, Protocol, runtime_checkable

import numpy as np

from walkswap.camera import CameraSetup

__all__ = ["API_VERSION", "MatchProblem", "MatchResult", "Matcher", "processing_mattes",
           "slide_onto_matte", "frame_score", "per_frame_result"]

API_VERSION = 1


@dataclass(frozen=True, eq=False)
class MatchProblem:
    """What a matcher is given.

    Attributes
    ----------
    frames : (N,) ndarray of int
        Plate frame numbers, ascending.
    mattes : (N, H, W) ndarray of bool
        The walker's matte per frame at full plate resolution (or any
        resolution matching ``setup.camera``).  Read-only when walkswap
        calls the matcher: copy before changing them.
    setup : CameraSetup
        Camera with walking line and subject height (given or estimated).
    """

    frames: np.ndarray
    mattes: np.ndarray
    setup: CameraSetup

    def __post_init__(self):
        frames = np.asarray(self.frames, dtype=int)
        mattes = np.asarray(self.mattes)
        if mattes.ndim != 3 or len(frames) != mattes.shape[0]:
            raise ValueError(f"mattes: expected (N, H, W) with N = {len(frames)} frames, "
                             f"got {mattes.shape}")
        if mattes.dtype != bool:
            mattes = mattes > 0
        cam = self.setup.camera
        if (mattes.shape[2], mattes.shape[1]) != (cam.width, cam.height):
            raise ValueError(f"mattes are {mattes.shape[2]}x{mattes.shape[1]} but the camera "
                             f"is {cam.width}x{cam.height}")
        if self.setup.walk is None or self.setup.height_m is None:
            raise ValueError("setup needs a walking line and a subject height "
                             "(estimate them first: walkswap.camera.complete_setup)")
        object.__setattr__(self, "frames", frames)
        object.__setattr__(self, "mattes", mattes)


@dataclass(frozen=True, eq=False)
class MatchResult:
    """What a matcher returns.

    Attributes
    ----------
    params : (N, 9) ndarray
        Metres / degrees in ``walkswap.body.PARAM_NAMES`` order; NaN rows
        for frames that could not be fitted.
    scores : (N,) ndarray
        Silhouette IoU of the fitted model with the matte, 0 where unfitted.
    reasons : tuple of (str or None)
        Why a frame has score 0 (``"no person"``, ...).
    stance : tuple of (str or None)
        ``"left"`` / ``"right"`` per frame.
    gait : dict
        ``period_frames`` and ``footholds`` (list of dicts with ``foot``,
        ``frame_on``, ``frame_off``, ``position``).
    evaluations : int
        Silhouette evaluations spent (for the benchmarks).
    """

    params: np.ndarray
    scores: np.ndarray
    reasons: tuple
    stance: tuple
    gait: dict = field(default_factory=dict)
    evaluations: int = 0
    summary: dict = field(default_factory=dict)


@runtime_checkable
class Matcher(Protocol):
    name: ClassVar[str]
    api_version: ClassVar[int]
    options: ClassVar[dict]

    def fit(self, problem: MatchProblem, *,
            progress: Callable[[int, int | None], None] | None = None) -> MatchResult: ...


def processing_mattes(problem: MatchProblem, *, target_height_px: int,
                      min_area_frac: float):
    """The rasterizer at the processing scale, the mattes there, and who is empty.

    The scale puts the walker's median matte height at ``target_height_px``.
    A frame whose downscaled matte has fewer than ``max(10, min_area_frac ×
    median area)`` pixels has no person.

    Returns
    -------
    raster : SilhouetteRasterizer
        For ``BodyModel(setup.height_m)`` at the processing scale.
    small : list of (h, w) bool ndarray
    empty : (N,) bool ndarray
    """
    from walkswap.body.model import BodyModel
    from walkswap.body.raster import SilhouetteRasterizer

    setup = problem.setup
    mattes = problem.mattes
    heights = [np.ptp(np.flatnonzero(m.any(axis=1))) + 1 for m in mattes if m.any()]
    px_h = float(np.median(heights)) if heights else setup.camera.height / 2
    scale = float(np.clip(target_height_px / max(px_h, 1.0), 0.05, 1.0))
    raster = SilhouetteRasterizer(setup.camera, BodyModel(setup.height_m), setup.walk,
                                  scale=scale)
    small = [raster.downscale_matte(m) for m in mattes]
    area = np.array([s.sum() for s in small])
    med = np.median(area[area > 0]) if np.any(area > 0) else 0
    return raster, small, area < max(10, min_area_frac * med)


# -- shared by the matchers that fit each frame on its own (global, annealing) --

def slide_onto_matte(raster, matte) -> float:
    """Body position ``q0`` (m) that puts the zero pose onto ``matte``.

    The start of a per-frame search: a pose with every angle 0 slid along
    the walking line, 301 positions over ±15 m, then 41 over ±10 cm around
    the best, scored by E_model.
    """
    from walkswap.match.energy import e_model_from_counts

    q = 0.0
    for offsets in (np.linspace(-15.0, 15.0, 301), np.linspace(-0.1, 0.1, 41)):
        cand = np.zeros((len(offsets), 9))
        cand[:, 0] = q + offsets
        q = float(cand[int(np.argmax(e_model_from_counts(raster.score(cand, matte)))), 0])
    return q


def frame_score(raster, params_row, matte) -> float:
    """Silhouette IoU of one fitted pose with its (processing-scale) matte."""
    from walkswap.match.energy import iou_from_counts

    return float(iou_from_counts(raster.score(np.asarray(params_row)[None], matte))[0])


def per_frame_result(params, scores, reasons, *, body, raster, period_frames=None,
                     notes=()) -> MatchResult:
    """The :class:`MatchResult` of a matcher without a leg plan.

    Each fitted frame's stance leg is the one the pelvis-height rule puts
    on the ground (:func:`walkswap.body.kinematics.pelvis_height`: the
    longer leg); there are no footholds.
    """
    from walkswap.body.kinematics import pelvis_height

    params = np.asarray(params, dtype=float)
    scores = np.asarray(scores, dtype=float)
    fitted = np.all(np.isfinite(params), axis=1)
    stance = [None] * len(params)
    if fitted.any():
        _, legs = pelvis_height(body, params[fitted][:, 5:7], params[fitted][:, 7:9])
        for i, leg in zip(np.flatnonzero(fitted), legs):
            stance[i] = "left" if leg == 0 else "right"
    return MatchResult(params=params, scores=scores, reasons=tuple(reasons),
                       stance=tuple(stance),
                       gait={"period_frames": period_frames, "footholds": []},
                       evaluations=int(raster.evaluations),
                       summary={"frames": len(params),
                                "fitted": int(np.isfinite(params[:, 0]).sum()),
                                "mean_score": float(scores[scores > 0].mean())
                                if np.any(scores > 0) else 0.0,
                                "processing_scale": raster.scale, "notes": list(notes)})
