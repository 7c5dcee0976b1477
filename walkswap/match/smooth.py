"""Smoothing of per-frame estimates: the Whittaker smoother with robust weights.

A Whittaker smoother (penalised least squares with a second-difference
penalty) is the discrete form of the smoothing spline of docs/design.md §4: it
minimises ``Σ w_t (q_t − z_t)² + λ Σ (Δ² q_t)²``.  Zero weights (frames
with no person) are bridged by the penalty, so gaps interpolate smoothly.
"""

from __future__ import annotations

import numpy as np

__all__ = ["whittaker", "robust_whittaker", "cutoff_to_lambda", "best_path"]


def cutoff_to_lambda(period_frames: float) -> float:
    """λ whose smoother halves a sinusoid of ``period_frames`` (frames).

    The Whittaker smoother's gain at frequency ω is ``1 / (1 + λ (2 − 2 cos ω)²)``;
    the half-gain point is where ``λ (2 − 2 cos ω)² = 1``.
    """
    w = 2 * np.pi / max(float(period_frames), 2.0)
    return float(1.0 / (2 - 2 * np.cos(w)) ** 2)


def whittaker(z, w=None, *, lam: float, prior=None, rho: float = 0.0) -> np.ndarray:
    """Smooth ``z`` (N,) with weights ``w`` (N,) and penalty ``lam``.

    With ``prior`` (N,) and ``rho`` > 0 the result is also pulled towards the
    prior: ``+ rho Σ (q_t − prior_t)²`` (a walking function the per-frame
    values refine).  NaN entries of ``z`` get zero weight.  Returns (N,)
    floats; all NaN if no entry has weight.
    """
    z = np.asarray(z, dtype=float)
    n = z.shape[0]
    w = np.ones(n) if w is None else np.asarray(w, dtype=float).copy()
    bad = ~np.isfinite(z)
    w[bad] = 0.0
    zz = np.where(bad, 0.0, z)
    if n == 0 or w.sum() <= 0:
        return np.full(n, np.nan)
    if n < 3:
        return np.full(n, float(np.sum(w * zz) / np.sum(w)))
    rhs = w * zz
    diag = w
    if prior is not None and rho > 0:
        pr = np.asarray(prior, dtype=float)
        ok = np.isfinite(pr)
        diag = w + rho * ok
        rhs = rhs + rho * np.where(ok, pr, 0.0)
    elif np.count_nonzero(w) < 2:  # underdetermined: constant
        return np.full(n, float(np.sum(w * zz) / np.sum(w)))
    # SciPy's sparse solver is imported here, at the first smoothing, not with
    # the matcher: ``walkswap track`` checks its inputs before it loads.
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    d = sparse.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n))
    a = sparse.diags(diag) + lam * (d.T @ d)
    return spsolve(a.tocsc(), rhs)


def robust_whittaker(z, w=None, *, lam: float, iterations: int = 4,
                     k: float = 2.5) -> tuple[np.ndarray, np.ndarray]:
    """Whittaker smoothing with Huber reweighting against outlier frames.

    Returns
    -------
    smooth : (N,) ndarray
    weights : (N,) ndarray
        Final weights (small for frames treated as outliers).
    """
    z = np.asarray(z, dtype=float)
    w0 = np.ones(len(z)) if w is None else np.asarray(w, dtype=float)
    w0 = np.where(np.isfinite(z), w0, 0.0)
    wt = w0.copy()
    s = whittaker(z, wt, lam=lam)
    for _ in range(iterations):
        r = np.where(w0 > 0, z - s, 0.0)
        used = np.abs(r[w0 > 0])
        if used.size == 0:
            break
        sigma = 1.4826 * np.median(used) + 1e-9
        u = np.abs(r) / (k * sigma)
        wt = w0 * np.where(u <= 1, 1.0, 1.0 / np.maximum(u, 1e-9))
        s = whittaker(z, wt, lam=lam)
    return s, wt


def best_path(energy, values, *, weight: float) -> np.ndarray:
    """The value sequence that maximises data fit minus second-difference roughness.

    Discrete form of docs/design.md §4's energy for one parameter whose per-frame
    energy is known on a grid of values: over all paths ``v_0 .. v_{N-1}``
    through ``values``, maximise

        Σ_t energy[v_t, t]  −  weight · Σ_t (v_{t+1} − 2 v_t + v_{t-1})²

    exactly, by dynamic programming over pairs of consecutive values
    (``O(N V³)``).  Unlike a local search from a starting curve, the path can
    jump to a distant value wherever the energy clearly prefers it, while
    frames whose energy is flat (the parameter hidden) are bridged by the
    smoothness term from the frames around them.

    Parameters
    ----------
    energy : (V, N) array_like
        Per-frame score of each candidate value (higher is better).
    values : (V,) array_like
        The candidate values, in the parameter's unit.
    weight : float
        Roughness weight per squared second difference (energy units per
        unit²); 0 gives the per-frame maximum.

    Returns
    -------
    (N,) ndarray of values.
    """
    e = np.asarray(energy, dtype=float)
    vals = np.asarray(values, dtype=float)
    if e.ndim != 2 or e.shape[0] != vals.shape[0]:
        raise ValueError(f"energy must be (V, N) with V = {vals.shape[0]} values, "
                         f"got shape {e.shape}")
    n = e.shape[1]
    if n == 0:
        return np.zeros(0)
    if n < 3 or weight <= 0:
        return vals[np.argmax(e, axis=0)]
    # penalty[u, v, w] for consecutive values u, v, w
    pen = weight * (vals[None, None, :] - 2.0 * vals[None, :, None] + vals[:, None, None]) ** 2
    cost = -(e[:, 0][:, None] + e[:, 1][None, :])          # cost[u, v] of the first pair
    backs = np.empty((n - 2, len(vals), len(vals)), dtype=np.int32)
    for t in range(2, n):
        total = cost[:, :, None] + pen                      # (u, v, w)
        backs[t - 2] = np.argmin(total, axis=0)             # best u for each (v, w)
        cost = np.take_along_axis(total, backs[t - 2][None], 0)[0] - e[:, t][None, :]
    v, w = np.unravel_index(int(np.argmin(cost)), cost.shape)
    path = np.empty(n, dtype=int)
    path[-1], path[-2] = w, v
    for t in range(n - 1, 1, -1):
        path[t - 2] = backs[t - 2][path[t - 1], path[t]]
    return vals[path]
