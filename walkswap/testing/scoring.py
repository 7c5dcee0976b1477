"""Scoring a fitted track against the true motion of a synthetic shot.

A binary matte cannot always tell which of the two alternating legs is the
left one (side-on, the silhouettes of the two labelings are identical), so
accuracy is scored under the better of the two *global* labelings, and every
frame where the per-frame best labeling changes counts as an identity switch.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SWAP", "swap_sides", "score_motion", "stance_sliding"]

#: Column permutation that exchanges left and right in a (N, 9) parameter array.
SWAP = np.array([0, 2, 1, 4, 3, 6, 5, 8, 7])

_GROUPS = {"hips": [5, 6], "knees": [7, 8], "shoulders": [1, 2], "elbows": [3, 4]}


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
        Estimated and true parameters (metres / degrees); NaN rows of
        ``est`` (unfitted frames) are left out.
    margin_deg : float
        A frame decides a labeling only where the two labelings' leg errors
        differ by more than this (the legs are apart); frames in between
        (legs crossing) cannot switch identity.

    Returns
    -------
    dict
        ``rmse`` {group: deg} for hips, knees, shoulders, elbows and
        ``position`` (m), ``swapped`` (the better global labeling is the
        swapped one), ``identity_switches`` (int), ``frames`` (scored).
    """
    est = np.asarray(est, dtype=float)
    true = np.asarray(true, dtype=float)
    ok = np.all(np.isfinite(est), axis=1) & np.all(np.isfinite(true), axis=1)
    e, t = est[ok], true[ok]
    direct = e - t
    swapped = swap_sides(e) - t
    use_swap = np.nansum(swapped[:, 1:] ** 2) < np.nansum(direct[:, 1:] ** 2)
    d = swapped if use_swap else direct
    rmse = {g: float(np.sqrt(np.mean(d[:, cols] ** 2))) for g, cols in _GROUPS.items()}
    rmse["position"] = float(np.sqrt(np.mean(d[:, 0] ** 2)))
    # per-frame labeling where the legs are apart
    e_direct = _leg_error(e, t)
    e_swap = _leg_error(swap_sides(e), t)
    label = np.where(e_swap + margin_deg < e_direct, 1,
                     np.where(e_direct + margin_deg < e_swap, 0, -1))
    decided = label[label >= 0]
    switches = int(np.count_nonzero(np.diff(decided))) if decided.size > 1 else 0
    return {"rmse": rmse, "swapped": bool(use_swap), "identity_switches": switches,
            "frames": int(ok.sum())}


def stance_sliding(ankles_l, ankles_r, stance) -> float:
    """Largest horizontal drift (m) of a planted ankle within one stance.

    Parameters
    ----------
    ankles_l, ankles_r : (N, 3) world ankle positions
    stance : sequence of "left" / "right" / None per frame
    """
    ank = {"left": np.asarray(ankles_l, float), "right": np.asarray(ankles_r, float)}
    worst = 0.0
    start = 0
    stance = list(stance) + [None]
    for i in range(1, len(stance)):
        if stance[i] != stance[start]:
            foot = stance[start]
            if foot is not None and i - start >= 2:
                p = ank[foot][start:i][:, [0, 2]]
                p = p[np.all(np.isfinite(p), axis=1)]
                if len(p) >= 2:
                    worst = max(worst, float(np.max(np.linalg.norm(p - p[0], axis=1))))
            start = i
    return worst
