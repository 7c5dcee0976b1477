"""Compiled (numba) loops of :class:`walkswap.body.raster.SilhouetteRasterizer`:
the counting of the silhouettes (:func:`score`) and the outlines of the limb
capsules, the head and the torso (:func:`capsule_polys`, :func:`head_polys`,
:func:`torso_polys`).

Imported on the first score, never at ``import walkswap``, and compiled once
(``cache=True`` keeps the machine code beside this file, or in numba's user
cache where that is read-only).  The rasterizer falls back to its numpy path
(:func:`walkswap.body.raster.row_spans` and :func:`walkswap.body.raster.span_counts`)
where numba is missing or ``WALKSWAP_NO_JIT=1``; the two give the same
counts (the tests compare them).

The rule is the numpy path's: a pixel of row ``y`` belongs to a convex
outline where its centre ``(x, y)`` lies in the outline's span
``[left, right)`` on that row, the span's ends being the crossings of the
edges that the row meets (an edge from ``ya`` to ``yb`` meets the rows
``min ≤ y < max``).  The crossing is computed with the same float64
operations in the same order as numpy does (no fused multiply-adds: numba
without ``fastmath`` rounds each product and sum), and a minimum or maximum
does not depend on the order it is taken in, so from the same outlines the
spans are the same integers on both paths.  (The compiled outlines
differ from numpy's by about 1e-12 px, from the trigonometry: a count can
only change where a pixel centre lies that close to an edge, which the
tests' 1200 random candidates never hit.)  The union of a candidate's outlines is counted row
by row: its spans sorted by their first column, each counting only past the
columns the earlier ones covered.  No image buffer is drawn.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["capsule_polys", "head_polys", "score", "torso_polys"]


@numba.njit(cache=True, nogil=True, inline="always")
def _column(x, w):
    # ceil(clip(x, -1, w + 1)), the first pixel centre at or right of x
    if x < -1.0:
        x = -1.0
    elif x > w + 1.0:
        x = w + 1.0
    return int(np.ceil(x))


@numba.njit(cache=True, nogil=True)
def score(polys, skip, which, mattes, out):
    """Model area and overlap of each candidate's silhouette against its matte.

    Parameters
    ----------
    polys : (K, P, V, 2) float64 ndarray
        P convex outlines of V vertices per candidate, pixel coordinates
        (pixel centres on integers), finite for every candidate not skipped.
    skip : (K,) bool ndarray
        Candidates that draw nothing (part of the body behind the camera).
    which : (K,) int64 ndarray
        Index into ``mattes`` of each candidate's matte.
    mattes : (N, h, w) uint8 ndarray
        0 or 1.
    out : (K, 3) int64 ndarray
        Column 0 receives ``|S∩M|`` and column 2 ``|M|``; column 1 is left
        alone.
    """
    k_all, p_all, v_all = polys.shape[0], polys.shape[1], polys.shape[2]
    h, w = mattes.shape[1], mattes.shape[2]
    left = np.empty(h)
    right = np.empty(h)
    count = np.zeros(h, np.int64)        # spans on each row so far
    a = np.empty((h, p_all), np.int64)   # their first and last columns, sorted by the first
    b = np.empty((h, p_all), np.int64)
    for k in range(k_all):
        if skip[k]:
            out[k, 0] = 0
            out[k, 2] = 0
            continue
        m = mattes[which[k]]
        y_first, y_last = h, -1
        for p in range(p_all):
            # the rows of the outline: ceil(min y) .. ceil(max y) - 1, in the image
            ymin, ymax = polys[k, p, 0, 1], polys[k, p, 0, 1]
            for v in range(1, v_all):
                yv = polys[k, p, v, 1]
                ymin = min(ymin, yv)
                ymax = max(ymax, yv)
            lo = max(np.ceil(ymin), 0.0)
            hi = min(np.ceil(ymax) - 1.0, h - 1.0)
            if hi < lo:
                continue
            r_lo, r_hi = int(lo), int(hi)
            for y in range(r_lo, r_hi + 1):
                left[y] = np.inf
                right[y] = -np.inf
            # rows new to this candidate start with no spans (a gap between
            # outlines included)
            if y_last < 0:
                y_first, y_last = r_lo, r_lo - 1
            for y in range(r_lo, y_first):
                count[y] = 0
            for y in range(y_last + 1, r_hi + 1):
                count[y] = 0
            y_first = min(y_first, r_lo)
            y_last = max(y_last, r_hi)
            for v in range(v_all):
                xa, ya = polys[k, p, v, 0], polys[k, p, v, 1]
                u = v + 1 if v + 1 < v_all else 0
                xb, yb = polys[k, p, u, 0], polys[k, p, u, 1]
                e_lo = max(np.ceil(min(ya, yb)), lo)
                e_hi = min(np.ceil(max(ya, yb)) - 1.0, hi)
                for y in range(int(e_lo), int(e_hi) + 1):
                    x = xa + (y - ya) * (xb - xa) / (yb - ya)
                    if x < left[y]:
                        left[y] = x
                    if x > right[y]:
                        right[y] = x
            for y in range(r_lo, r_hi + 1):
                c0 = max(_column(left[y], w), 0)
                c1 = min(_column(right[y], w) - 1, w - 1)
                if c1 >= c0:
                    # insertion sort by the first column
                    j = count[y]
                    while j > 0 and a[y, j - 1] > c0:
                        a[y, j] = a[y, j - 1]
                        b[y, j] = b[y, j - 1]
                        j -= 1
                    a[y, j] = c0
                    b[y, j] = c1
                    count[y] += 1
        area = 0
        overlap = 0
        for y in range(y_first, y_last + 1):
            end = -1
            row = m[y]
            for j in range(count[y]):
                c0 = max(a[y, j], end + 1)
                c1 = b[y, j]
                if c1 >= c0:
                    area += c1 - c0 + 1
                    for x in range(c0, c1 + 1):
                        overlap += row[x]
                    end = c1
        out[k, 0] = overlap
        out[k, 2] = area


@numba.njit(cache=True, nogil=True, inline="always")
def _chord_scale(step):
    # walkswap.body.raster._chord_scale of one step
    step = abs(step)
    if step < 1e-9:
        step = 1e-9
    return np.sqrt(step / np.sin(min(step, np.pi - 1e-9)))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def capsule_polys(joints, ends, radius, taper, R, C, f, c, t, inner, min_depth, out, valid):
    """Outlines of the limb capsules, as ``SilhouetteRasterizer._capsule_polys`` draws them.

    The same arithmetic in the same order per vertex as the numpy path
    (projection, end radii, the tangent angle, the two end arcs with the
    chord-area fix); the trigonometric functions are the C library's, which
    may differ from numpy's vectorised ones in the last bit, so the
    vertices agree to about 1e-12 px, not bit for bit (the counting only
    changes where a pixel centre lies exactly on an edge).

    Parameters
    ----------
    joints : (K, J, 3) float64 ndarray
        World points of each candidate (joints, feet and hands).
    ends : (P, 2) int64 ndarray
        Each capsule's two point indices into ``joints``.
    radius : (P,) float64 ndarray
    taper : (P, 2) float64 ndarray
        The radius factor at each end.
    R : (3, 3), C : (3,), f : float, c : (2,)
        Camera rotation (world to camera), centre, focal length and principal
        point, in processing pixels.
    t : (m,) float64 ndarray
        0..1 along an arc; ``inner`` : (m,) 0 at the arc's ends, 1 inside.
    min_depth : float
        Camera depth (m) an end must pass to count as in front of the camera.
    out : (K, P, 2m, 2) float64 ndarray
        Receives the outlines: the arc round end b, then the one round end a.
    valid : (K, P) bool ndarray
        Receives whether both ends lie in front of the camera.
    """
    k_all, p_all, m = joints.shape[0], ends.shape[0], t.shape[0]
    two_pi = 2.0 * np.pi
    for k in range(k_all):
        for p in range(p_all):
            ua0, ua1, za = _project(joints, k, ends[p, 0], R, C, f, c)
            ub0, ub1, zb = _project(joints, k, ends[p, 1], R, C, f, c)
            ra = f * radius[p] * taper[p, 0] / za
            if ra < 0.0:
                ra = 0.0
            rb = f * radius[p] * taper[p, 1] / zb
            if rb < 0.0:
                rb = 0.0
            v0, v1 = ub0 - ua0, ub1 - ua1
            dist = np.hypot(v0, v1)
            if dist > 1e-9:
                ux, uy, s = v0 / dist, v1 / dist, (ra - rb) / dist
            else:
                ux, uy, s = 1.0, 0.0, np.sign(ra - rb)
            if s < -1.0:
                s = -1.0
            elif s > 1.0:
                s = 1.0
            beta = np.arccos(s)
            # arc on end b: -beta..beta around +u; on end a: beta..2pi-beta around -u
            for end in range(2):
                if end == 0:
                    x0, y0, r, span = ub0, ub1, rb, 2.0 * beta
                else:
                    x0, y0, r, span = ua0, ua1, ra, two_pi - 2.0 * beta
                scale = _chord_scale(span / (m - 1)) - 1.0
                for i in range(m):
                    if end == 0:
                        th = beta * (2.0 * t[i] - 1.0)
                    else:
                        th = beta + (two_pi - 2.0 * beta) * t[i]
                    g = r * (1.0 + inner[i] * scale)
                    gc = g * np.cos(th)
                    gs = g * np.sin(th)
                    out[k, p, end * m + i, 0] = x0 + gc * ux - gs * uy
                    out[k, p, end * m + i, 1] = y0 + gc * uy + gs * ux
            valid[k, p] = za > min_depth and zb > min_depth


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _project(joints, k, j, R, C, f, c):
    # the pixel and depth of point j of candidate k
    return _project_xyz(joints[k, j, 0], joints[k, j, 1], joints[k, j, 2], R, C, f, c)


@numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def _project_xyz(x0, x1, x2, R, C, f, c):
    # camera coordinates (p - C) R^T, then the pixel: (x / z) f + c
    d0, d1, d2 = x0 - C[0], x1 - C[1], x2 - C[2]
    x = d0 * R[0, 0] + d1 * R[0, 1] + d2 * R[0, 2]
    y = d0 * R[1, 0] + d1 * R[1, 1] + d2 * R[1, 2]
    z = d0 * R[2, 0] + d1 * R[2, 1] + d2 * R[2, 2]
    return x / z * f + c[0], y / z * f + c[1], z


@numba.njit(cache=True, nogil=True, error_model="numpy")
def head_polys(joints, head, radius, R, C, f, c, cos_k, sin_k, chord, min_depth, out, valid):
    """The head sphere's outline, as ``SilhouetteRasterizer._head_poly`` draws it.

    The circle where the viewing cone from the camera touches the sphere
    (centre ``joints[:, head]``, ``radius``), sampled at the angles whose
    cosines and sines are ``cos_k``, ``sin_k`` and widened by ``chord`` (the
    chord-area factor), projected.  The numpy path's arithmetic in its
    order (world up is +y, so the cone's first axis is ``(-w_z, 0, w_x)``
    normalised); vertices to about 1e-12 px of numpy's.

    ``out`` (K, n, 2) receives the outlines, ``valid`` (K,) whether the
    camera is outside the sphere and every vertex in front of it.
    """
    r = radius
    r_min = r * 1.001
    for k in range(joints.shape[0]):
        c0, c1, c2 = joints[k, head, 0], joints[k, head, 1], joints[k, head, 2]
        w0, w1, w2 = c0 - C[0], c1 - C[1], c2 - C[2]
        d = np.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        ok = d > r_min
        if not (d >= r_min or d != d):          # np.maximum(d, r_min), NaN kept
            d = r_min
        n0, n1, n2 = w0 / d, w1 / d, w2 / d
        s = r * r / d
        m0, m1, m2 = c0 - s * n0, c1 - s * n1, c2 - s * n2
        q = r / d
        rho = r * np.sqrt(1.0 - q * q) * chord
        depth = w0 * R[2, 0] + w1 * R[2, 1] + w2 * R[2, 2]
        # e1 = cross(wn, up) / |.|, e2 = cross(wn, e1)
        a0, a1, a2 = n1 * 0.0 - n2 * 1.0, n2 * 0.0 - n0 * 0.0, n0 * 1.0 - n1 * 0.0
        norm = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if norm < 1e-12:
            norm = 1e-12
        a0, a1, a2 = a0 / norm, a1 / norm, a2 / norm
        b0, b1, b2 = n1 * a2 - n2 * a1, n2 * a0 - n0 * a2, n0 * a1 - n1 * a0
        front = depth > min_depth
        for i in range(cos_k.shape[0]):
            gc, gs = rho * cos_k[i], rho * sin_k[i]
            u, v, z = _project_xyz(m0 + gc * a0 + gs * b0, m1 + gc * a1 + gs * b1,
                                   m2 + gc * a2 + gs * b2, R, C, f, c)
            out[k, i, 0] = u
            out[k, i, 1] = v
            front = front and z > min_depth
        valid[k] = ok and front


@numba.njit(cache=True, nogil=True, error_model="numpy")
def torso_polys(joints, pelvis, pelvis_y, length, half_width, half_depth, shear, fwd, lat,
                R, C, f, c, t, inner, min_depth, out, valid):
    """The torso cylinder's outline, as ``SilhouetteRasterizer._torso_poly`` draws it.

    An elliptic cylinder (half axes ``half_width`` along ``lat`` and
    ``half_depth`` along ``fwd``) from the pelvis height ``pelvis_y`` up by
    ``length``, its top cap moved forward by ``shear``: the arcs of the top
    then the bottom ellipse that bound it as seen from the camera, between
    the generator lines where the viewing rays graze the side.  The numpy
    path's arithmetic in its order; vertices to about 1e-12 px of numpy's.

    ``out`` (K, 2m, 2) receives the outlines, ``valid`` (K,) whether the
    camera is outside both caps' cylinders and every vertex, and the trunk's
    middle, are in front of it.
    """
    m = t.shape[0]
    two_pi = 2.0 * np.pi
    cam_y = C[1]
    mid_up, mid_fwd = 0.5 * length, 0.5 * shear
    for k in range(joints.shape[0]):
        p0, p1, p2 = joints[k, pelvis, 0], joints[k, pelvis, 1], joints[k, pelvis, 2]
        # the trunk's middle: pelvis + (length / 2) up + (shear / 2) forward
        q0 = p0 + mid_up * 0.0 + mid_fwd * fwd[0]
        q1 = p1 + mid_up * 1.0 + mid_fwd * fwd[1]
        q2 = p2 + mid_up * 0.0 + mid_fwd * fwd[2]
        ok = ((q0 - C[0]) * R[2, 0] + (q1 - C[1]) * R[2, 1] + (q2 - C[2]) * R[2, 2]) > min_depth
        y_bot = pelvis_y[k]
        y_top = y_bot + length
        for cap in range(2):
            if cap == 0:
                y, x0, x1, x2 = y_top, p0 + shear * fwd[0], 0.0 + shear * fwd[1], p2 + shear * fwd[2]
            else:
                y, x0, x1, x2 = y_bot, p0, 0.0, p2
            e0, e1, e2 = x0 - C[0], x1 - C[1], x2 - C[2]
            A = (e0 * lat[0] + e1 * lat[1] + e2 * lat[2]) / half_width
            B = (e0 * fwd[0] + e1 * fwd[1] + e2 * fwd[2]) / half_depth
            rho = np.hypot(A, B)
            ok = ok and rho > 1.0 + 1e-9
            theta0 = np.arctan2(B, A)
            rr = rho if (rho >= 1.0 + 1e-9 or rho != rho) else 1.0 + 1e-9
            gamma = np.arccos(-1.0 / rr)
            near = two_pi - 2.0 * gamma
            # a cap's near arc bounds the outline when the camera is on the
            # cap's far side of its plane (below the top, above the bottom)
            if cap == 0:
                start = theta0 - gamma
                span = -near if cam_y < y else 2.0 * gamma
            else:
                start = theta0 + gamma
                span = near if cam_y > y else -2.0 * gamma
            scale = _chord_scale(span / (m - 1)) - 1.0
            for i in range(m):
                phi = start + span * t[i]
                g = 1.0 + inner[i] * scale
                gc = half_width * g * np.cos(phi)
                gs = half_depth * g * np.sin(phi)
                u, v, z = _project_xyz(x0 + gc * lat[0] + gs * fwd[0] + y * 0.0,
                                       x1 + gc * lat[1] + gs * fwd[1] + y * 1.0,
                                       x2 + gc * lat[2] + gs * fwd[2] + y * 0.0, R, C, f, c)
                out[k, cap * m + i, 0] = u
                out[k, cap * m + i, 1] = v
                ok = ok and z > min_depth
        valid[k] = ok
