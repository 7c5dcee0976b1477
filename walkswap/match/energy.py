"""The matching energy (docs/design.md §4, thesis equation 1).

    E = −W_m Σ_t E_model(p_t) + W_s Σ_i E_spline(q_i)

Notation as in docs/design.md: S is the person region (the matte) and M the
model silhouette at frame t.  Lower E is better.

Counts
------
The rasterizer (:meth:`walkswap.body.raster.SilhouetteRasterizer.score`)
returns one row of counts per candidate pose, columns
:data:`COUNT_COLUMNS` = ``("overlap", "matte", "model")`` =
``(|S∩M|, |S|, |M|)`` in processing-scale pixels.  Every function here that
takes ``counts`` uses that order.

Spline term normalisation
-------------------------
The nine parameters mix metres (position) and degrees (angles).  Each
parameter's series is divided by its entry of :data:`DEFAULT_SPLINE_SCALE`
before its roughness is taken, so one weight ``W_s`` applies to all: with
the defaults, one unit of the spline term is a second difference of 1 cm
in position or 1° in an angle, squared.  A natural walk at 25 fps has per
frame second differences of about 1°–1.5° in the hips (a 25° swing over a
28-frame cycle) and well under 1 cm in position.

Default weights: ``W_m = 1`` (E_model is in processing pixels) and
``W_s = 1`` (:data:`DEFAULT_SPLINE_WEIGHT`), chosen at a 320×180
processing size, where a limb covers about 100–200 pixels: a single-frame
5° spike in one angle costs 6·25 = 150 units, about the pixels one limb
misplaced by its own width loses.  Scale ``W_s`` with the processing pixel
area when matching at another size.
"""

from __future__ import annotations

import numpy as np

__all__ = ["COUNT_COLUMNS", "DEFAULT_SPLINE_SCALE", "DEFAULT_SPLINE_WEIGHT",
           "DEFAULT_MODEL_WEIGHT", "e_model", "e_model_from_counts", "iou_from_counts",
           "e_spline", "total_energy"]

#: Column order of a counts array: (|S∩M|, |S|, |M|).
COUNT_COLUMNS = ("overlap", "matte", "model")

#: Per-parameter unit of the spline term: metres for position, degrees for angles.
DEFAULT_SPLINE_SCALE = (0.01, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)

DEFAULT_MODEL_WEIGHT = 1.0
DEFAULT_SPLINE_WEIGHT = 1.0


def e_model(S, M) -> int:
    """E_model = 2·|S∩M| − |S̄∩M| − |S∩M̄| (docs/design.md §4).

    Parameters
    ----------
    S : (h, w) bool array_like
        Person region (matte).
    M : (h, w) bool array_like
        Model silhouette.

    Returns
    -------
    int
        Overlap rewarded twice, model outside the matte and matte outside the
        model penalised once per pixel.
    """
    s = np.asarray(S).astype(bool, copy=False)
    m = np.asarray(M).astype(bool, copy=False)
    if s.shape != m.shape or s.ndim != 2:
        raise ValueError(f"S, M: expected two (h, w) masks of one shape, got {s.shape} "
                         f"and {m.shape}")
    both = int(np.count_nonzero(s & m))
    model_only = int(np.count_nonzero(~s & m))
    matte_only = int(np.count_nonzero(s & ~m))
    return 2 * both - model_only - matte_only


def _counts(counts) -> np.ndarray:
    c = np.asarray(counts)
    if c.ndim == 1:
        c = c[None]
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"counts: expected shape (K, 3) with columns {COUNT_COLUMNS}, "
                         f"got {np.shape(counts)}")
    return c


def e_model_from_counts(counts) -> np.ndarray:
    """E_model from counts ``(|S∩M|, |S|, |M|)``.

    ``2a − (|M| − a) − (|S| − a) = 4a − |S| − |M|`` with ``a = |S∩M|``.

    Parameters
    ----------
    counts : (K, 3) or (3,) array_like
        Columns :data:`COUNT_COLUMNS`.

    Returns
    -------
    (K,) ndarray
        Integer energies (float where the counts were float, e.g. NaN rows
        for frames without a matte).
    """
    c = _counts(counts)
    return 4 * c[:, 0] - c[:, 1] - c[:, 2]


def iou_from_counts(counts) -> np.ndarray:
    """Intersection over union ``|S∩M| / (|S| + |M| − |S∩M|)``.

    Parameters
    ----------
    counts : (K, 3) or (3,) array_like
        Columns :data:`COUNT_COLUMNS`.

    Returns
    -------
    (K,) float ndarray
        In [0, 1]; 0 where both regions are empty (no evidence).
    """
    c = _counts(counts).astype(float)
    union = c[:, 1] + c[:, 2] - c[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(union > 0, c[:, 0] / np.where(union > 0, union, 1.0), 0.0)


def e_spline(q, *, kind: str = "second_difference", lam: float | None = None):
    """Roughness of parameter series; NaN frames are skipped.

    Parameters
    ----------
    q : (N,) or (N, P) array_like
        One series per column, one row per frame (consecutive frames).
        NaN marks frames without a value (no person).
    kind : {"second_difference", "smoothing_spline"}
        ``"second_difference"``: sum of squared second differences
        ``(q[t+1] − 2 q[t] + q[t−1])²`` over the triples of consecutive
        frames that are all finite.  ``"smoothing_spline"``: residual sum of
        squares of :func:`scipy.interpolate.make_smoothing_spline` fitted to
        the finite frames (against their frame indices).
    lam : float, optional
        Smoothing parameter for ``"smoothing_spline"`` (None: chosen by
        generalised cross-validation).

    Returns
    -------
    float or (P,) ndarray
        A float for 1-D input, one value per column otherwise; 0 for a series
        with too few finite frames.
    """
    a = np.asarray(q, dtype=float)
    if a.ndim not in (1, 2):
        raise ValueError(f"q: expected shape (N,) or (N, P), got {a.shape}")
    cols = a[:, None] if a.ndim == 1 else a
    if kind == "second_difference":
        if cols.shape[0] < 3:
            out = np.zeros(cols.shape[1])
        else:
            d2 = cols[2:] - 2.0 * cols[1:-1] + cols[:-2]
            out = np.sum(np.where(np.isfinite(d2), d2 * d2, 0.0), axis=0)
    elif kind == "smoothing_spline":
        from scipy.interpolate import make_smoothing_spline

        out = np.zeros(cols.shape[1])
        frames = np.arange(cols.shape[0], dtype=float)
        for j in range(cols.shape[1]):
            ok = np.isfinite(cols[:, j])
            if np.count_nonzero(ok) < 5:
                continue
            x, y = frames[ok], cols[ok, j]
            spline = make_smoothing_spline(x, y, lam=lam)
            out[j] = float(np.sum((y - spline(x)) ** 2))
    else:
        raise ValueError(f"kind: expected 'second_difference' or 'smoothing_spline', "
                         f"got {kind!r}")
    return float(out[0]) if a.ndim == 1 else out


def total_energy(model_energies, params, *, w_m: float = DEFAULT_MODEL_WEIGHT,
                 w_s: float = DEFAULT_SPLINE_WEIGHT, scale=DEFAULT_SPLINE_SCALE,
                 kind: str = "second_difference") -> float:
    """The sequence energy ``−W_m Σ_t E_model + W_s Σ_i E_spline(q_i / scale_i)``.

    Parameters
    ----------
    model_energies : (N,) array_like
        E_model per frame (NaN frames, e.g. no matte, are skipped).
    params : (N, 9) array_like
        The nine parameters per frame, position in metres and angles in
        degrees (:data:`walkswap.body.PARAM_NAMES` order); NaN rows skipped.
    w_m, w_s : float
        Weights, defaults in the module docstring.
    scale : (9,) array_like
        Per-parameter unit of the spline term (:data:`DEFAULT_SPLINE_SCALE`).
    kind : str
        Roughness measure, see :func:`e_spline`.

    Returns
    -------
    float
        Lower is better.
    """
    em = np.asarray(model_energies, dtype=float)
    p = np.asarray(params, dtype=float)
    if em.ndim != 1:
        raise ValueError(f"model_energies: expected shape (N,), got {em.shape}")
    if p.ndim != 2 or p.shape != (em.shape[0], 9):
        raise ValueError(f"params: expected shape ({em.shape[0]}, 9), got {p.shape}")
    sc = np.asarray(scale, dtype=float)
    if sc.shape != (9,) or not np.all(sc > 0):
        raise ValueError(f"scale: expected 9 positive numbers, got {scale!r}")
    if not (np.isfinite(w_m) and np.isfinite(w_s) and w_m >= 0 and w_s >= 0):
        raise ValueError(f"w_m, w_s: expected non-negative weights, got {w_m!r}, {w_s!r}")
    rough = e_spline(p / sc, kind=kind)
    return float(-w_m * np.nansum(em) + w_s * np.sum(rough))
