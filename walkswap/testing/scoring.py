"""Scoring a fitted track against the true motion of a synthetic shot.

Unfitted frames (non-finite rows) are failures, never silently dropped:
:func:`score_motion` gives ``inf`` RMSE while any frame is unfitted and
:func:`stance_sliding` ``inf`` where a planted ankle is missing.

A binary matte cannot always tell which of the two alternating legs is the
left one (side-on, the silhouettes of the two labelings are identical), so
accuracy is scored under the better of the two *global* labelings, and every
frame where the per-frame best labeling changes counts as an identity switch.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SWAP", "GROUPS", "swap_sides", "score_motion", "stance_sliding"]

#: Column permutation that exchanges left and right in a (N, 9) parameter array.
SWAP = np.array([0, 2, 1, 4, 3, 6, 5, 8, 7])

#: Parameter columns of each joint group.
GROUPS = {"hips": [5, 6], "knees": [7, 8], "shoulders": [1, 2], "elbows": [3, 4]}


def swap_sides(params) -> np.ndarray:
    """The same motion with left and right exchanged."""
    return np.asarray(params)[..., SWAP]


def _leg_error(est, true):
    d = est[:, 5:9] - true[:, 5:9]
    return np.sqrt(np.nanmean(d * d, axis=1))


def score_motion(est, true, *, margin_deg: float = 8.0) -> dict:
    """RMSE per parameter group and identity switches.

    Parameters
    ----------
    est, true : (N, 9) array_like
        Estimated and true parameters (metres / degrees).  A row of ``est``
        with any non-finite value is an *unfitted* frame: it counts as a
        failure, not as absent -- while any frame is unfitted every entry of
        ``rmse`` is ``inf`` (``rmse_fitted`` holds the errors over the
        fitted frames alone, for diagnosis).
    margin_deg : float
        A frame decides a labeling only where the two labelings' leg errors
        differ by more than this (the legs are apart); frames in between
        (legs crossing) cannot switch identity.

    Returns
    -------
    dict
        ``rmse`` {group: deg} for hips, knees, shoulders, elbows and
        ``position`` (m), ``inf`` where any frame is unfitted;
        ``rmse_fitted`` the same over the fitted frames; ``swapped`` (the
        better global labeling is the swapped one), ``identity_switches``
        (int, over the fitted frames), ``frames`` (fitted frames scored),
        ``unfitted`` (int).

    Raises
    ------
    ValueError
        The shapes differ or are not (N, 9), or ``true`` is not finite.
    """
    est = np.asarray(est, dtype=float)
    true = np.asarray(true, dtype=float)
    if est.ndim != 2 or est.shape[1] != 9 or est.shape != true.shape:
        raise ValueError(f"est, true: expected two (N, 9) arrays, got {est.shape} and "
                         f"{true.shape}")
    if not np.all(np.isfinite(true)):
        raise ValueError("true: the true motion must be finite in every frame")
    ok = np.all(np.isfinite(est), axis=1)
    unfitted = int(np.count_nonzero(~ok))
    e, t = est[ok], true[ok]
    if len(e) == 0:
        nan = {g: float("nan") for g in (*GROUPS, "position")}
        return {"rmse": {g: float("inf") for g in nan}, "rmse_fitted": nan, "swapped": False,
                "identity_switches": 0, "frames": 0, "unfitted": unfitted}
    direct = e - t
    swapped = swap_sides(e) - t
    use_swap = np.sum(swapped[:, 1:] ** 2) < np.sum(direct[:, 1:] ** 2)
    d = swapped if use_swap else direct
    fitted = {g: float(np.sqrt(np.mean(d[:, cols] ** 2))) for g, cols in GROUPS.items()}
    fitted["position"] = float(np.sqrt(np.mean(d[:, 0] ** 2)))
    rmse = dict(fitted) if unfitted == 0 else {g: float("inf") for g in fitted}
    # per-frame labeling where the legs are apart
    e_direct = _leg_error(e, t)
    e_swap = _leg_error(swap_sides(e), t)
    label = np.where(e_swap + margin_deg < e_direct, 1,
                     np.where(e_direct + margin_deg < e_swap, 0, -1))
    decided = label[label >= 0]
    switches = int(np.count_nonzero(np.diff(decided))) if decided.size > 1 else 0
    return {"rmse": rmse, "rmse_fitted": fitted, "swapped": bool(use_swap),
            "identity_switches": switches, "frames": int(ok.sum()), "unfitted": unfitted}


def stance_sliding(ankles_l, ankles_r, stance) -> float:
    """Largest horizontal drift (m) of a planted ankle within one stance.

    Parameters
    ----------
    ankles_l, ankles_r : (N, 3) world ankle positions
    stance : sequence of "left" / "right" / None per frame

    Returns
    -------
    float
        The largest distance of the planted ankle from where it was at the
        first frame of its stance, over all stances of two frames or more;
        ``inf`` where a planted ankle is not finite in some frame of its
        stance (an unfitted frame is a failure, not a frame left out).
    """
    ank = {"left": np.asarray(ankles_l, float), "right": np.asarray(ankles_r, float)}
    if not len(ank["left"]) == len(ank["right"]) == len(stance):
        raise ValueError(f"ankles_l, ankles_r, stance: expected the same length, got "
                         f"{len(ank['left'])}, {len(ank['right'])}, {len(stance)}")
    worst = 0.0
    start = 0
    stance = list(stance) + [None]
    for i in range(1, len(stance)):
        if stance[i] != stance[start]:
            foot = stance[start]
            if foot is not None and i - start >= 2:
                p = ank[foot][start:i][:, [0, 2]]
                if not np.all(np.isfinite(p)):
                    return float("inf")
                worst = max(worst, float(np.max(np.linalg.norm(p - p[0], axis=1))))
            start = i
    return worst
