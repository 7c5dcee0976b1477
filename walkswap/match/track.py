"""From mattes to a :class:`~walkswap.tracks.PoseTrack`: run a matcher, add joints.

:func:`fit_shot` is the track stage (the camera set-up completed from the
mattes, then :func:`fit_track`); :func:`fit_track` fits a complete set-up.
"""

from __future__ import annotations

import copy
import dataclasses
import os
from numbers import Integral, Real

import numpy as np

from walkswap.body.kinematics import forward_kinematics
from walkswap.body.model import JOINT_NAMES, PARAM_NAMES, BodyModel
from walkswap.camera import CameraSetup
from walkswap.errors import InputError, MatchError, PluginError
from walkswap.match.base import MatchProblem, MatchResult
from walkswap.plugins import call_plugin, create_plugin, plugin_fault
from walkswap.tracks import PoseTrack

__all__ = ["fit_shot", "fit_walkers", "fit_track", "result_to_track", "check_result",
           "model_silhouettes", "check_trackable", "require_fitted", "MIN_WALKER_FRAMES"]

#: Fewest frames with a moving person in them that a shot must have to be
#: tracked: the whole-sequence matchers need the walk's speed and at least
#: part of a step.
MIN_WALKER_FRAMES = 8

#: Focal lengths tried, as factors of the assumed one, where the camera is
#: estimated from the walker and the walk does not show the lens (a level
#: camera, a side-on walk): about 75°, 60°, 45°, 32° and 22° along the long
#: side for the default 60° lens, a phone's wide camera to a camcorder or
#: surveillance camera zoomed in (docs/matching.md, "The lens where the walk
#: does not show it").
LENS_FACTORS = (0.8, 1.0, 1.4, 2.0, 3.0)
#: How much higher another lens's mean silhouette IoU must be than the
#: assumed lens's to replace it: the assumed lens is the prior, and set-ups
#: a pixel apart already change the fit's IoU by up to about 0.01 (the
#: discrete searches of the fit; docs/matching.md).
LENS_MARGIN = 0.01


def _frame_of(frames, i) -> int:
    return int(frames[i])


def _params_array(params, n: int, fault) -> np.ndarray:
    """The (n, 9) float array of ``params``, or the first thing wrong with it."""
    names = None
    if isinstance(params, dict):
        names = list(params)
    elif isinstance(params, np.ndarray) and params.dtype.names:
        names = list(params.dtype.names)
    if names is not None:
        unknown = [k for k in names if k not in PARAM_NAMES]
        missing = [k for k in PARAM_NAMES if k not in names]
        problems = []
        if unknown:
            problems.append(f"unknown name(s) {', '.join(map(repr, unknown))}")
        if missing:
            problems.append(f"missing {', '.join(missing)}")
        what = "; ".join(problems) if problems else "the right names"
        raise fault(f"fit() returned parameters by name ({what}); expected an (N, 9) array "
                    f"with the columns {', '.join(PARAM_NAMES)}")
    try:
        p = np.asarray(params, dtype=float)
    except (TypeError, ValueError) as exc:
        raise fault(f"fit() returned parameters that are not an array of numbers: "
                    f"{type(exc).__name__}: {exc}") from None
    if p.ndim != 2 or p.shape[1] != len(PARAM_NAMES):
        raise fault(f"fit() returned parameters of shape {p.shape}, expected ({n}, 9): the "
                    f"columns {', '.join(PARAM_NAMES)}")
    if p.shape[0] != n:
        raise fault(f"fit() returned parameters for {p.shape[0]} frames, the shot has {n}")
    return p


def _per_frame(values, n: int, what: str, fault) -> list:
    try:
        out = list(values)
    except TypeError:
        raise fault(f"fit() returned {what} as {type(values).__name__}, expected one entry "
                    f"per frame") from None
    if len(out) != n:
        raise fault(f"fit() returned {len(out)} {what} for {n} frames")
    return out


def _check_gait(gait, fault) -> None:
    if not isinstance(gait, dict):
        raise fault(f"fit() returned gait as {type(gait).__name__}, expected a dict")
    period = gait.get("period_frames")
    if period is not None and (isinstance(period, bool) or not isinstance(period, Real)
                               or not np.isfinite(period) or period <= 0):
        raise fault(f"fit() returned gait.period_frames {period!r}, expected a positive "
                    f"number or None")
    footholds = gait.get("footholds", [])
    if not isinstance(footholds, (list, tuple)):
        raise fault(f"fit() returned gait.footholds as {type(footholds).__name__}, "
                    f"expected a list")
    for k, fh in enumerate(footholds):
        where = f"fit() returned gait.footholds[{k}]"
        if not isinstance(fh, dict) or not {"foot", "frame_on", "frame_off",
                                            "position"} <= set(fh):
            raise fault(f"{where} {fh!r:.80}; expected a dict with foot, frame_on, "
                        f"frame_off, position")
        if fh["foot"] not in ("left", "right"):
            raise fault(f"{where}.foot {fh['foot']!r}, expected 'left' or 'right'")
        for key in ("frame_on", "frame_off"):
            v = fh[key]
            if isinstance(v, bool) or not isinstance(v, Real) or not np.isfinite(v) \
                    or float(v) != int(v):
                raise fault(f"{where}.{key} {v!r}, expected a frame number")
        if fh["frame_off"] < fh["frame_on"]:
            raise fault(f"{where}: frame_off {fh['frame_off']} is before frame_on "
                        f"{fh['frame_on']}")
        try:
            pos = np.asarray(fh["position"], dtype=float)
        except (TypeError, ValueError):
            pos = None
        if pos is None or pos.shape not in ((), (3,)) or not np.all(np.isfinite(pos)):
            raise fault(f"{where}.position {fh['position']!r:.80}, expected a finite "
                        f"position along the walking line or 3 finite world coordinates")


def check_result(result, n: int, name, *, frames=None) -> MatchResult:
    """Stop a matcher plugin that returns the wrong thing, naming it and the first bad frame.

    A frame that could not be fitted is data: NaN parameters with score 0
    (and, preferably, a reason).  Everything else must be well formed.

    Parameters
    ----------
    result : object
        What the matcher's ``fit`` returned.
    n : int
        The number of frames of the problem.
    name : str or object
        The matcher's entry-point name, or the matcher instance (whose name
        and distribution the registry knows: :func:`walkswap.plugins.plugin_identity`).
    frames : (n,) array_like of int, optional
        The plate frame numbers, to name frames by; default ``0 .. n-1``.

    Returns
    -------
    MatchResult
        ``result``, unchanged.

    Raises
    ------
    PluginError
        Naming the matcher (and, for a per-frame fault, the plate frame):
        not a :class:`MatchResult`; parameters that are not an ``(n, 9)``
        array of numbers in :data:`~walkswap.body.model.PARAM_NAMES` order
        (also: given by name), infinite, or NaN on a frame with a positive
        score; scores that are not ``n`` numbers in [0, 1]; reasons that are
        not text or None; stance other than ``"left"``, ``"right"`` or None;
        a malformed ``gait``; ``summary`` not a dict (``girth`` a
        number from 0.5 to 2, ``notes`` a list of text); ``evaluations`` not
        an int >= 0.
    """
    frames = np.arange(n) if frames is None else np.asarray(frames, dtype=int)

    def fault(message, frame=None):
        if isinstance(name, str):
            return PluginError(message, plugin=name, frame=frame)
        return plugin_fault(name, message, frame=frame)

    if not isinstance(result, MatchResult):
        raise fault(f"fit() returned {type(result).__name__}, expected a MatchResult")
    p = _params_array(result.params, n, fault)
    bad = ~np.isfinite(p) & ~np.isnan(p)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise fault(f"fit() returned an infinite {PARAM_NAMES[j]} ({p[i, j]}); use NaN "
                    f"parameters and score 0 for a frame that cannot be fitted",
                    _frame_of(frames, i))
    try:
        s = np.asarray(result.scores, dtype=float)
    except (TypeError, ValueError):
        raise fault(f"fit() returned scores that are not numbers: {result.scores!r:.80}") \
            from None
    if s.ndim != 1 or s.shape[0] != n:
        raise fault(f"fit() returned scores of shape {s.shape} for {n} frames")
    outside = ~((s >= 0.0) & (s <= 1.0))    # NaN is outside too
    if outside.any():
        i = int(np.argmax(outside))
        raise fault(f"fit() returned score {s[i]}, outside [0, 1]", _frame_of(frames, i))
    nan_scored = np.isnan(p).any(axis=1) & (s > 0)
    if nan_scored.any():
        i = int(np.argmax(nan_scored))
        which = [PARAM_NAMES[j] for j in np.flatnonzero(np.isnan(p[i]))]
        raise fault(f"fit() returned NaN {', '.join(which)} with score {s[i]:.3g}; a frame "
                    f"that cannot be fitted has NaN parameters and score 0",
                    _frame_of(frames, i))
    reasons = _per_frame(result.reasons, n, "reasons", fault)
    for i, r in enumerate(reasons):
        if r is not None and not isinstance(r, str):
            raise fault(f"fit() returned reason {r!r:.80}, expected text or None",
                        _frame_of(frames, i))
    stance = _per_frame(result.stance, n, "stance values", fault)
    for i, v in enumerate(stance):
        if v not in ("left", "right", None):
            raise fault(f"fit() returned stance {v!r:.80}, expected 'left', 'right' or None",
                        _frame_of(frames, i))
    _check_gait(result.gait, fault)
    summary = result.summary
    if not isinstance(summary, dict):
        raise fault(f"fit() returned summary as {type(summary).__name__}, expected a dict")
    girth = summary.get("girth", 1.0)
    if isinstance(girth, bool) or not isinstance(girth, Real) or not 0.5 <= girth <= 2.0:
        raise fault(f"fit() returned summary['girth'] {girth!r:.80}, expected a number from "
                    f"0.5 to 2 (the body model's girth factor)")
    props = summary.get("proportions", {})
    if props:
        from walkswap.body.model import proportions_problem

        why = (f"{type(props).__name__}, expected a mapping" if not isinstance(props, dict)
               else proportions_problem(props))
        if why is not None:
            raise fault(f"fit() returned summary['proportions']: {why}")
    lean = summary.get("lean_deg", 0.0)
    if isinstance(lean, bool) or not isinstance(lean, Real) or not abs(lean) <= 15.0:
        raise fault(f"fit() returned summary['lean_deg'] {lean!r:.80}, expected a number from "
                    f"-15 to 15 (the trunk's lean, degrees)")
    notes = summary.get("notes", [])
    if not isinstance(notes, (list, tuple)) or not all(isinstance(t, str) for t in notes):
        raise fault("fit() returned summary['notes'] that is not a list of text")
    ev = result.evaluations
    if isinstance(ev, bool) or not isinstance(ev, Integral) or ev < 0:
        raise fault(f"fit() returned evaluations {ev!r:.80}, expected an int >= 0")
    return result


def track_body(track) -> BodyModel:
    """The fitted body of a track: its height, girth (from the thigh radius),
    proportions and trunk lean (standard and upright where the file has none)."""
    return BodyModel.from_tracks_body(track.body, track.setup.height_m)


def result_to_track(result: MatchResult, frames, setup: CameraSetup, *, matcher: dict,
                    source: dict, notes=(), walker: dict | None = None) -> PoseTrack:
    """Assemble the tracks object: parameters, joints in 3D and 2D, gait."""
    frames = np.asarray(frames, dtype=int)
    body = BodyModel(setup.height_m, girth=float(result.summary.get("girth", 1.0)),
                     proportions=tuple((result.summary.get("proportions") or {}).items()),
                     lean_deg=float(result.summary.get("lean_deg", 0.0)))
    params = np.array(result.params, dtype=float)
    # Flexions below 0 are a matcher's rounding; the file forbids them.
    for c in (3, 4, 7, 8):
        params[:, c] = np.where(np.isfinite(params[:, c]), np.maximum(params[:, c], 0.0),
                                np.nan)
    ok = np.all(np.isfinite(params), axis=1)
    n = len(frames)
    j3 = np.full((n, len(JOINT_NAMES), 3), np.nan)
    if ok.any():
        pose = forward_kinematics(body, setup.walk, params[ok])
        j3[ok] = pose.joints
    j2 = setup.camera.project(j3)
    reasons = list(result.reasons)
    scores = np.where(ok, np.clip(result.scores, 0.0, 1.0), 0.0)
    for i in np.flatnonzero(~ok):
        params[i] = np.nan
        reasons[i] = reasons[i] or "not fitted"
    stance = tuple(s if ok[i] else None for i, s in enumerate(result.stance))
    visible, flags = _visibility(setup, body, params, ok)
    segs = body.segment_lengths()
    body_d = {"height_m": body.height_m,
              "segments": {"thigh": segs["thigh_length"], "shank": segs["shank_length"],
                           "upper_arm": segs["upper_arm_length"],
                           "forearm": segs["forearm_length"],
                           "torso": segs["torso_length"],
                           "shoulder_width": segs["shoulder_width"],
                           "hip_joint_offset": segs["hip_joint_offset"],
                           "neck_to_head": segs["neck_to_head"],
                           "ankle_height": segs["ankle_height"]},
              "radii": {k: v for k, v in segs.items() if k.endswith("radius")
                        or k.startswith("torso_half")}}
    if body.proportions or body.lean_deg:
        body_d["proportions"] = body.proportions_dict()
        body_d["lean_deg"] = body.lean_deg
    footholds = []
    for fh in result.gait.get("footholds", []):
        pos = fh["position"]
        if np.ndim(pos) == 0:
            pos = setup.walk.point_at(float(pos)).tolist()
        footholds.append({"foot": fh["foot"], "frame_on": int(fh["frame_on"]),
                          "frame_off": int(fh["frame_off"]), "position": list(map(float, pos))})
    period = result.gait.get("period_frames")
    summary = dict(result.summary)
    if "camera_estimate" in setup.extra:  # the walker-only camera and its uncertainty
        summary["camera_estimate"] = setup.extra["camera_estimate"]
    warnings = list(notes) + list(summary.pop("notes", []))
    unfitted = int((~ok).sum())
    if unfitted:
        warnings.append(f"{unfitted} of {n} frames not fitted")
    partly = sum(1 for f in flags if "partly_outside" in f)
    if partly:
        warnings.append(f"{partly} frame(s): person partly outside the picture, fitted to "
                        f"the part in view (visible_fraction in the tracks)")
    from collections import Counter

    for reason, count in Counter(r for r in reasons if r).most_common():
        warnings.append(f"{count} frame(s): {reason}")
    summary["warnings"] = warnings
    summary["evaluations"] = int(result.evaluations)
    summary["message"] = (f"{int(ok.sum())}/{n} frames fitted, mean score "
                          f"{float(scores[ok].mean()) if ok.any() else 0.0:.3f}")
    return PoseTrack(frames=frames, params=params, scores=scores, setup=setup,
                     camera_estimated=bool(setup.estimated), body=body_d,
                     gait={"period_frames": float(period) if period else None,
                           "footholds": footholds},
                     source=source, matcher=matcher, stance=stance, reasons=tuple(reasons),
                     joints3d={name: j3[:, k] for k, name in enumerate(JOINT_NAMES)},
                     joints2d={name: j2[:, k] for k, name in enumerate(JOINT_NAMES)},
                     summary=summary, visible_fraction=visible, flags=flags,
                     walker=walker)


#: A fitted body with less of its silhouette than this inside the picture is
#: flagged ``partly_outside``.
PARTLY_OUTSIDE_BELOW = 0.99


def _visibility(setup, body, params, ok):
    """Per frame: the share of the fitted silhouette in the picture, and the flags."""
    from walkswap.body.raster import SilhouetteRasterizer

    n = len(params)
    visible = np.full(n, np.nan)
    if ok.any():
        cam = setup.camera
        # about 480 px on the long side: a share to 0.005 at a fraction of
        # the cost of the full resolution
        scale = min(1.0, 480.0 / max(cam.width, cam.height))
        raster = SilhouetteRasterizer(cam, body, setup.walk, scale=scale)
        visible[ok] = raster.visible_fraction(params[ok])
    flags = tuple(("partly_outside",) if ok[i] and np.isfinite(visible[i])
                  and visible[i] < PARTLY_OUTSIDE_BELOW else () for i in range(n))
    return visible, flags


def fit_track(mattes, frames, setup: CameraSetup, *, matcher: str = "stepwise",
              options: dict | None = None, source: dict | None = None, notes=(),
              progress=None, walker: dict | None = None):
    """Fit the walker's motion to the mattes and return a PoseTrack.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
    frames : (N,) plate frame numbers
    setup : CameraSetup
        Complete (walking line and height known: see
        :func:`walkswap.camera.complete_setup`).
    matcher : str
        Registered matcher name.
    options : dict, optional
        Matcher options.
    walker : dict, optional
        Which walker of several the mattes hold (``PoseTrack.walker``; see
        :func:`fit_walkers`).

    Returns
    -------
    PoseTrack

    Raises
    ------
    PluginError
        The matcher cannot be loaded or constructed, ``fit`` raises anything
        but a :class:`~walkswap.errors.WalkswapError` (the original is the
        ``__cause__``), or it returns a result :func:`check_result` refuses
        or that makes no valid tracks file; the message names the matcher,
        its distribution and the first bad frame.
    MatchError
        The mattes do not fit the camera, or the matcher cannot run at all.
    """
    instance = create_plugin("matcher", matcher, options)
    frames = np.asarray(frames, dtype=int)
    # The matcher sees read-only views and its own copy of the set-up: the
    # caller's mattes (kept for the QC images, occlusion and composite) and
    # frame numbers cannot be changed through it.
    try:
        problem = MatchProblem(frames=_read_only(frames), mattes=_read_only(mattes),
                               setup=copy.deepcopy(setup))
    except ValueError as exc:
        raise MatchError(str(exc)) from None
    result = call_plugin(instance, "fit()", instance.fit, problem, progress=progress)
    check_result(result, len(frames), instance, frames=frames)
    cam = setup.camera
    src = {"pattern": None, "first_frame": int(frames[0]), "last_frame": int(frames[-1]),
           "width": cam.width, "height": cam.height, "fps": float(setup.fps)}
    src.update(source or {})
    from walkswap.plugins import list_plugins

    version = next((p.version for p in list_plugins("matcher") if p.name == matcher), None)
    info = {"name": matcher, "options": dict(getattr(instance, "config", options or {})),
            "version": version}
    try:
        track = result_to_track(result, frames, setup, matcher=info, source=src, notes=notes,
                                walker=walker)
        # What write_tracks will do: a result that passes check_result but
        # cannot be written (a summary JSON cannot hold) is the plugin's fault.
        from walkswap.tracks.io import checked_text, track_to_dict

        checked_text(track_to_dict(track))
    except (TypeError, ValueError, InputError) as exc:
        raise plugin_fault(instance, f"fit() returned a result that makes no valid tracks "
                                     f"file: {exc}") from exc
    return track


def model_silhouettes(track, *, rows=None, scale: float = 1.0):
    """The fitted standard model's silhouette for every row of ``track`` (or of ``rows``).

    ``rows``, optional: only these rows (indices into the track), in this
    order (a frame chunk).  ``scale``: drawn at this scale of the camera's
    resolution and given back at full resolution (nearest neighbour), where
    the outline need not be exact.

    The body is the one the track was fitted with: its height, and the
    girth its recorded thigh radius implies (``result_to_track`` writes the
    fitted body's radii).

    Yields
    ------
    (H, W) bool ndarray
        At the track camera's full resolution; all False for unfitted rows.
    """
    import cv2

    from walkswap.body.raster import SilhouetteRasterizer

    setup = track.setup
    body = track_body(track)
    raster = SilhouetteRasterizer(setup.camera, body, setup.walk, scale=scale)
    empty = (setup.camera.height, setup.camera.width)
    for i in range(len(track.params)) if rows is None else rows:
        p = track.params[i]
        if not np.all(np.isfinite(p)):
            yield np.zeros(empty, bool)
        elif scale == 1.0:
            yield raster.render(p) > 0
        else:
            small = (raster.render(p) > 0).astype(np.uint8)
            yield cv2.resize(small, empty[::-1], interpolation=cv2.INTER_NEAREST) > 0


def check_trackable(mattes, frames, *, path=None) -> np.ndarray:
    """Refuse, before the camera and the fit, a shot in which no walker can be tracked.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
    frames : (N,) plate frame numbers
    path : str, optional
        The shot, to name in the message.

    Returns
    -------
    (N,) bool ndarray
        The frames with a moving person in the matte.

    Raises
    ------
    MatchError
        One line saying why: no moving person in any frame; the matte covers
        most of the picture (the plate does not match the frames); or too
        short (fewer than :data:`MIN_WALKER_FRAMES` frames with a person).
    """
    m = np.asarray(mattes)
    frames = np.asarray(frames, dtype=int)
    if m.ndim != 3 or m.shape[0] != len(frames) or len(frames) == 0:
        raise MatchError(f"expected one matte per frame, got {m.shape} for {len(frames)} frames",
                         path=path)
    n, h, w = m.shape
    area = m.reshape(n, -1).sum(axis=1)
    present = area >= max(50, int(2e-4 * h * w))
    if not present.any():
        raise MatchError("no moving person in the shot: the matte is empty in every frame "
                         "(nobody walks through, or the walker never moves and is part of "
                         "the clean plate)", path=path)
    if np.median(area[present]) > 0.5 * h * w:
        raise MatchError("the matte covers most of the picture: the clean plate does not "
                         "match the frames (did the camera move, or the light change?)",
                         path=path)
    k = int(present.sum())
    if k < MIN_WALKER_FRAMES:
        from walkswap.io.sequence import format_frames

        which = format_frames([int(f) for f in frames[present]], limit=5)
        raise MatchError(f"too short to track: a moving person is in {k} frame(s) ({which}); "
                         f"tracking needs at least {MIN_WALKER_FRAMES}", path=path)
    return present


def require_fitted(track, *, path=None):
    """``track``, or a :class:`MatchError` saying why not one frame of it is fitted."""
    if np.any(track.fitted):
        return track
    from collections import Counter

    reasons = Counter(r for r in track.reasons if r)
    why = reasons.most_common(1)[0][0] if reasons else "no frame could be fitted"
    raise MatchError(f"no walker could be tracked: {why}", path=path)


def _read_only(a) -> np.ndarray:
    view = np.asarray(a).view()
    view.flags.writeable = False
    return view


def fit_shot(seq, *, mattes, camera=None, height_m=None, focal_px=None, fps=None,
             matcher="stepwise", options=None, walker=None, progress=None):
    """The track stage for one walker: complete the camera set-up and fit the track.

    Parameters
    ----------
    seq : walkswap.io.Sequence
        The shot (its pattern and frame numbers go into the track).
    mattes : (N, H, W) bool ndarray
        One matte per frame of ``seq``.
    camera : str or os.PathLike or CameraSetup, optional
        A camera file, an already loaded set-up, or None to estimate the
        camera from the mattes.
    height_m, focal_px, fps : float, optional
        What the camera file does not give (see
        :func:`walkswap.camera.complete_setup`); ``fps`` defaults to a
        movie's own rate.
    matcher : str
        Matcher plugin name.
    options : dict, optional
        The matcher's options.
    walker : int, optional
        Which walker to fit (1-based, in order of appearance:
        :func:`walkswap.match.walkers.find_walkers`).  Default: the only
        one, or the first of several (the track's summary then says so).
    progress : callable, optional
        ``progress(done, total)`` in the matcher's units of work.

    Returns
    -------
    PoseTrack

    Raises
    ------
    InputError
        The set-up cannot be completed (naming the camera file), or there is
        no walker ``walker``.
    PluginError, MatchError
        As for :func:`fit_track`; a MatchError also when no walker can be
        tracked at all.
    """
    return fit_walkers(seq, mattes=mattes, camera=camera, height_m=height_m, focal_px=focal_px,
                       fps=fps, matcher=matcher, options=options,
                       walkers=[walker] if walker is not None else "first",
                       progress=progress)[0]


def fit_walkers(seq, *, mattes, camera=None, height_m=None, focal_px=None, fps=None,
                matcher="stepwise", options=None, walkers=None, progress=None) -> list:
    """The track stage: every walker of the shot (or the ones asked for), one track each.

    The shot's mattes are split into walkers
    (:func:`walkswap.match.walkers.find_walkers`: people one after another,
    or side by side without overlapping); each walker's track spans the whole
    shot, fitted on the mattes with only that walker's columns, in that
    walker's frames (the others are "no person").  The camera is estimated
    from each walker's own mattes unless given; the walking line is always
    each walker's own.

    Parameters
    ----------
    walkers : list of int, "first" or None
        The walkers to fit (1-based); None: all of them; ``"first"``: the
        first one, noting in its summary how many there are.
    Other parameters
        As for :func:`fit_shot`.

    Returns
    -------
    list of PoseTrack
        In walker order; with several walkers each track's
        :attr:`~walkswap.tracks.PoseTrack.walker` is
        ``{"index", "count", "first_frame", "last_frame"}`` (None for a shot
        with one walker).
    """
    from walkswap.camera import complete_setup
    from walkswap.camera_files import load_camera_file
    from walkswap.match.walkers import find_walkers, walker_mattes

    if fps is None:
        fps = getattr(seq, "fps", None)       # a movie's own rate
    base = camera
    frames = [int(f) for f in seq.frames]
    mattes = np.asarray(mattes)
    h, w = mattes.shape[1:]
    if camera is not None and not isinstance(camera, CameraSetup):
        from walkswap.io.chan import plate_pixel_aspect

        aspect = plate_pixel_aspect(seq.path(frames[0])) if hasattr(seq, "path") else 1.0
        base = load_camera_file(camera, width=w, height=h, pixel_aspect=aspect)
    check_trackable(mattes, frames, path=seq.pattern)
    found = find_walkers(mattes, frames, min_frames=MIN_WALKER_FRAMES)
    count = max(1, len(found))      # nobody moving along: the whole matte as one walker
    if walkers is None:
        chosen = list(range(1, count + 1))
    elif walkers == "first":
        chosen = [1]
    else:
        chosen = [int(k) for k in walkers]
        for k in chosen:
            if not 1 <= k <= count:
                spans = ", ".join(f"{x.id}: frames {x.first}-{x.last}" for x in found) or "none"
                raise InputError(f"walker {k}: the shot holds {count} walker(s) ({spans})",
                                 path=seq.pattern)
    tracks = []
    for k in chosen:
        if count == 1:
            # one walker: the whole matte, as it is (a pillar may split the
            # walker's blob; nothing needs cutting)
            sub = mattes
            span = (found[0].first, found[0].last) if found else (frames[0], frames[-1])
        else:
            wk = found[k - 1]
            i0 = frames.index(wk.first)
            sub = np.zeros_like(mattes, dtype=bool)
            sub[i0:i0 + len(wk.frames)] = walker_mattes(mattes, frames, wk)
            span = (wk.first, wk.last)
        try:
            setup, notes = complete_setup(base, sub, width=w, height=h, height_m=height_m,
                                          focal_px=focal_px, fps=fps)
            if base is None and focal_px is None:
                setup, notes = _choose_lens(setup, notes, sub, frames, width=w, height=h,
                                            height_m=height_m, fps=fps, matcher=matcher,
                                            options=options)
        except InputError as exc:
            if exc.path is None and isinstance(camera, (str, os.PathLike)):
                raise InputError(exc.message, path=camera) from None
            if exc.path is None:
                raise InputError(exc.message, path=seq.pattern) from None
            raise
        notes, info = list(notes), None
        if count > 1:
            notes.append(f"the shot holds {count} walkers; this track is walker {k} "
                         f"(frames {span[0]}-{span[1]})")
            info = {"index": k, "count": count, "first_frame": int(span[0]),
                    "last_frame": int(span[1])}
        track = fit_track(sub, frames, setup, matcher=matcher, options=options,
                          source={"pattern": seq.pattern}, notes=notes, progress=progress,
                          walker=info)
        tracks.append(require_fitted(track, path=seq.pattern))
    return tracks


def _choose_lens(setup, notes, mattes, frames, *, width, height, height_m, fps, matcher,
                 options):
    """The focal length the walk does not show, chosen by the body model's fit.

    Where the camera estimated from the walker's head and foot points had
    to assume its lens (``focal_source`` "assumed": a level camera or a
    side-on walk), the walker's silhouettes still depend on it: the
    perspective across the picture (how much of the trunk's front or back
    shows towards the sides, the head and feet seen from the camera's
    height) differs between a wide and a long lens at the same walker size.
    The camera is estimated again with each focal length of
    :data:`LENS_FACTORS` times the assumed one, the stepwise matcher fits
    each without its refinement step, and the set-up whose fit has the
    highest mean silhouette IoU over the frames with a person (unfitted
    frames count 0) is kept, the assumed lens unless another beats it by
    :data:`LENS_MARGIN`.  Only for the ``stepwise`` matcher; the
    estimate stays marked unreliable, with the choice in its notes.
    """
    from walkswap.camera import complete_setup

    est = (setup.extra or {}).get("camera_estimate") or {}
    if matcher != "stepwise" or est.get("focal_source") != "assumed":
        return setup, notes
    present = np.asarray(mattes).reshape(len(mattes), -1).any(axis=1)
    quick = {**(options or {}), "refine": False}
    f0 = float(est["focal_px"])
    best = None
    for k in LENS_FACTORS:
        try:
            cand, cand_notes = (setup, notes) if k == 1.0 else complete_setup(
                None, mattes, width=width, height=height, height_m=height_m,
                focal_px=f0 * k, fps=fps)
            track = fit_track(mattes, frames, cand, matcher=matcher, options=quick)
        except (InputError, MatchError):
            continue
        score = float(np.sum(np.where(track.fitted, track.scores, 0.0)) / max(present.sum(), 1))
        if k == 1.0:
            score += LENS_MARGIN
        if best is None or score > best[0]:
            best = (score, k, cand, cand_notes)
    if best is None or best[1] == 1.0:
        return setup, notes
    _score, k, cand, cand_notes = best
    f = f0 * k
    hfov = 2.0 * np.degrees(np.arctan(0.5 * max(width, height) / f))
    chosen = (f"the walk does not show the focal length: {f:.0f} px ({hfov:.0f} deg along the "
              f"long side) chosen by the body model's fit among {LENS_FACTORS[0]:g}-"
              f"{LENS_FACTORS[-1]:g} x the assumed {f0:.0f} px; give --focal-px if known")
    extra = dict(cand.extra)
    ce = dict(extra.get("camera_estimate") or {})
    reasons = [r for r in ce.get("reasons", ()) if "focal" not in r]
    ce.update({"focal_source": "silhouette fit", "focal_std_px": float(est.get(
        "focal_std_px", 0.0)) * k, "reliable": False, "reasons": [chosen] + reasons})
    extra["camera_estimate"] = ce
    cand = dataclasses.replace(cand, extra=extra)
    out = []
    for line in cand_notes:
        if line.startswith("camera estimated from the walker: focal"):
            line = line.replace("(given)", "(silhouette fit)")
            if "(UNRELIABLE)" not in line:
                line = line.replace("; give --camera", " (UNRELIABLE); give --camera")
            out.append(line)
            out.append("camera estimate unreliable: " + chosen)
        else:
            out.append(line)
    return cand, out
