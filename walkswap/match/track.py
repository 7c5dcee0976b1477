"""From mattes to a :class:`~walkswap.tracks.PoseTrack`: run a matcher, add joints."""

from __future__ import annotations

import numpy as np

from walkswap.body.kinematics import forward_kinematics
from walkswap.body.model import JOINT_NAMES, BodyModel
from walkswap.camera import CameraSetup
from walkswap.errors import MatchError, PluginError
from walkswap.match.base import MatchProblem, MatchResult
from walkswap.plugins import load_plugin
from walkswap.tracks import PoseTrack

__all__ = ["fit_track", "result_to_track", "check_result"]


def check_result(result, n: int, name: str) -> MatchResult:
    """Stop a matcher plugin that returns the wrong thing, naming it."""
    if not isinstance(result, MatchResult):
        raise PluginError(f"fit() returned {type(result).__name__}, expected MatchResult",
                          plugin=name)
    p = np.asarray(result.params, dtype=float)
    if p.shape != (n, 9):
        raise PluginError(f"fit() returned params of shape {p.shape}, expected ({n}, 9)",
                          plugin=name)
    if np.any(np.isinf(p)):
        raise PluginError("fit() returned infinite parameters", plugin=name)
    s = np.asarray(result.scores, dtype=float)
    if s.shape != (n,) or np.any(~np.isfinite(s)):
        raise PluginError("fit() returned scores that are not N finite numbers", plugin=name)
    if len(result.reasons) != n or len(result.stance) != n:
        raise PluginError("fit() returned reasons/stance of the wrong length", plugin=name)
    return result


def result_to_track(result: MatchResult, frames, setup: CameraSetup, *, matcher: dict,
                    source: dict, notes=()) -> PoseTrack:
    """Assemble the tracks object: parameters, joints in 3D and 2D, gait."""
    frames = np.asarray(frames, dtype=int)
    body = BodyModel(setup.height_m, girth=float(result.summary.get("girth", 1.0)))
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
    footholds = []
    for fh in result.gait.get("footholds", []):
        pos = fh["position"]
        if np.ndim(pos) == 0:
            pos = setup.walk.point_at(float(pos)).tolist()
        footholds.append({"foot": fh["foot"], "frame_on": int(fh["frame_on"]),
                          "frame_off": int(fh["frame_off"]), "position": list(map(float, pos))})
    period = result.gait.get("period_frames")
    summary = dict(result.summary)
    warnings = list(notes) + list(summary.pop("notes", []))
    unfitted = int((~ok).sum())
    if unfitted:
        warnings.append(f"{unfitted} of {n} frames not fitted")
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
                     summary=summary)


def fit_track(mattes, frames, setup: CameraSetup, *, matcher: str = "stepwise",
              options: dict | None = None, source: dict | None = None, notes=(),
              progress=None):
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
    """
    cls = load_plugin("matcher", matcher)
    instance = cls(**(options or {}))
    frames = np.asarray(frames, dtype=int)
    try:
        problem = MatchProblem(frames=frames, mattes=mattes, setup=setup)
    except ValueError as exc:
        raise MatchError(str(exc)) from None
    try:
        result = instance.fit(problem, progress=progress)
    except (MatchError, PluginError):
        raise
    except Exception as exc:
        raise PluginError(f"fit() failed: {type(exc).__name__}: {exc}", plugin=matcher) from exc
    check_result(result, len(frames), matcher)
    cam = setup.camera
    src = {"pattern": None, "first_frame": int(frames[0]), "last_frame": int(frames[-1]),
           "width": cam.width, "height": cam.height, "fps": float(setup.fps)}
    src.update(source or {})
    from walkswap.plugins import list_plugins

    version = next((p.version for p in list_plugins("matcher") if p.name == matcher), None)
    info = {"name": matcher, "options": dict(getattr(instance, "config", options or {})),
            "version": version}
    return result_to_track(result, frames, setup, matcher=info, source=src, notes=notes)
