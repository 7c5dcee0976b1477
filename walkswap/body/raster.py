"""Fast silhouette rasterizer of the standard body (docs/design.md §3–§4).

The matcher's hot loop scores thousands of candidate poses against one
matte.  :class:`SilhouetteRasterizer` does it in two stages:

1. numpy, vectorised over all K candidates and all primitives at once:
   forward kinematics, projection, and one convex outline polygon per
   primitive (pixel coordinates).  Where numba is there the outlines come
   from compiled loops (:mod:`walkswap.body._raster_jit`: ``capsule_polys``,
   ``head_polys``, ``torso_polys``; 3-10x faster than numpy's): the same
   arithmetic, with the C library's trigonometry, so the vertices agree
   with numpy's to about 1e-12 px; the forward kinematics stay numpy;
2. counting, without drawing an image: on every pixel row each outline
   covers one span of columns; the union of a candidate's spans is counted
   row by row, against the matte's pixels in it.  A compiled loop does this
   (:mod:`walkswap.body._raster_jit`, numba); the numpy path
   (:func:`row_spans`, :func:`span_counts`) gives the same counts, where
   numba is missing or ``WALKSWAP_NO_JIT=1``.

Outlines (the projection of each convex primitive is convex):

- capsules (neck, arms, legs): the convex hull of the two end circles of
  radius ``f·r/z`` (perspective tapers them), exact tangent lines; the leg
  capsules also taper in 3-D (``BodyModel.thigh_taper``, ``shank_taper``:
  the end radii are ``r`` times those factors);
- head sphere: the exact outline, the projection of the circle where the
  viewing cone touches the sphere;
- torso elliptic cylinder: the exact outline, two vertical generator lines
  where the viewing rays graze the side, joined by the visible arcs of the
  top and bottom ellipses.

Pixel convention: pixel ``(row, col)`` covers ``[col − ½, col + ½]`` at the
processing scale (OpenCV's, and that of :meth:`walkswap.camera.Camera.scaled`),
so a model pixel is set where its centre lies inside the outline: on row
``y``, the pixels ``x`` with ``left ≤ x < right``, where ``left`` and
``right`` are the outline's crossings of the line through the row's centres
(an edge from ``ya`` to ``yb`` crosses the rows ``min ≤ y < max``).  Shapes
are neither grown nor shrunk: the silhouette's area is the outline's, within
pixel quantisation.

Notation (docs/design.md §4): S is the person region (the matte), M the model
silhouette.  :meth:`SilhouetteRasterizer.score` returns the columns
``(|S∩M|, |S|, |M|)`` = (overlap, matte area, model area), as
:func:`walkswap.match.energy.e_model_from_counts` expects.
"""

from __future__ import annotations

import functools
import math
import threading

import cv2
import numpy as np

from walkswap import _jit
from walkswap._cpu import available_cores
from walkswap.body.kinematics import _as_params, forward_kinematics, joint_index
from walkswap.body.model import JOINT_NAMES, PART_NAMES, BodyModel
from walkswap.camera import WORLD_UP, Camera, WalkLine

__all__ = ["SilhouetteRasterizer", "PRIMITIVE_NAMES", "PART_PRIMITIVES", "row_spans",
           "span_counts"]

#: Primitive order inside the rasterizer.
PRIMITIVE_NAMES = ("head", "neck", "torso", "upper_arm_l", "forearm_l", "upper_arm_r",
                   "forearm_r", "thigh_l", "shank_l", "foot_l", "thigh_r", "shank_r", "foot_r")

#: Primitives of each part group.
PART_PRIMITIVES = {
    "head": ("head", "neck"),
    "torso": ("torso",),
    "arm_l": ("upper_arm_l", "forearm_l"),
    "arm_r": ("upper_arm_r", "forearm_r"),
    "leg_l": ("thigh_l", "shank_l", "foot_l"),
    "leg_r": ("thigh_r", "shank_r", "foot_r"),
}

#: Points the feet hang from, appended after the skeleton's joints: the flat
#: foot's axis runs from the heel point to the toe point (docs/body-model.md).
_FOOT_POINTS = ("heel_l", "toe_l", "heel_r", "toe_r", "hand_l", "hand_r")

# (primitive, joint a, joint b, radius attribute)
_CAPSULES = (
    ("neck", "neck", "head", "neck_radius"),
    ("upper_arm_l", "shoulder_l", "elbow_l", "upper_arm_radius"),
    ("forearm_l", "elbow_l", "hand_l", "forearm_radius"),
    ("upper_arm_r", "shoulder_r", "elbow_r", "upper_arm_radius"),
    ("forearm_r", "elbow_r", "hand_r", "forearm_radius"),
    ("thigh_l", "hip_l", "knee_l", "thigh_radius"),
    ("shank_l", "knee_l", "ankle_l", "shank_radius"),
    ("foot_l", "heel_l", "toe_l", "foot_radius"),
    ("thigh_r", "hip_r", "knee_r", "thigh_radius"),
    ("shank_r", "knee_r", "ankle_r", "shank_radius"),
    ("foot_r", "heel_r", "toe_r", "foot_radius"),
)


def _point_index(name: str) -> int:
    if name in _FOOT_POINTS:
        return len(JOINT_NAMES) + _FOOT_POINTS.index(name)
    return joint_index(name)

_COORD_LIMIT = 1.0e5             # px; outlines are clipped to this (points near the camera)
_MIN_DEPTH = 1e-3                # m; closer points count as behind the camera
_CHUNK = 4096                    # candidates projected per numpy batch
_NUMPY_CHUNK = 32                # candidates counted per batch on the numpy path


#: Threads the compiled scoring loop splits a batch of candidates over
#: (``None``: the cores this process may run on, at most 4).  The loop
#: runs outside Python's lock; the counts do not depend on the split.
SCORE_THREADS: int | None = None
_SPLIT_MIN = 64                  # candidates per thread below which one thread scores all


def _score_threads() -> int:
    if SCORE_THREADS is not None:
        return max(1, int(SCORE_THREADS))
    return min(4, available_cores())


def _score_threaded(jit, polys, skip, which, mattes, out) -> None:
    """``jit.score`` over the candidates, split in contiguous parts over threads.

    Each part writes its own rows of ``out``; the calling thread scores the
    last part, and the threads are joined before returning (none outlives
    the call).
    """
    k = len(polys)
    n = min(_score_threads(), k // _SPLIT_MIN)
    if n < 2:
        jit.score(polys, skip, which, mattes, out)
        return
    bounds = np.linspace(0, k, n + 1).round().astype(int)
    errors = []

    def part(a, b):
        try:
            jit.score(polys[a:b], skip[a:b], which[a:b], mattes, out[a:b])
        except BaseException as exc:  # noqa: BLE001 - re-raised in the caller
            errors.append(exc)

    threads = [threading.Thread(target=part, args=(int(a), int(b)), daemon=True)
               for a, b in zip(bounds[:-2], bounds[1:-1])]
    for t in threads:
        t.start()
    part(int(bounds[-2]), int(bounds[-1]))
    for t in threads:
        t.join()
    if errors:
        raise errors[0]


@functools.lru_cache(maxsize=1)
def _load_jit():
    """The compiled scoring loop (:mod:`walkswap.body._raster_jit`), or None
    (numba missing or failing, or ``WALKSWAP_NO_JIT=1``: see :mod:`walkswap._jit`)."""
    return _jit.load("walkswap.body._raster_jit")


def row_spans(polys, h: int, w: int):
    """Column spans of convex outlines on the pixel rows of an ``h × w`` image.

    Parameters
    ----------
    polys : (..., V, 2) float ndarray
        Convex outlines, vertices in order, pixel coordinates (pixel centres
        on integers), finite.
    h, w : int
        The image's rows and columns.

    Returns
    -------
    c0, c1 : (..., h) int64 ndarrays
        On row ``y`` the outline covers the pixels ``c0[..., y]`` to
        ``c1[..., y]`` inclusive (their centres lie in ``[left, right)``),
        clipped to the image; ``c1 < c0`` where it covers none.
    """
    p = np.asarray(polys, dtype=float)
    x, y = p[..., 0, None], p[..., 1, None]
    xb, yb = np.roll(x, -1, axis=-2), np.roll(y, -1, axis=-2)
    rows = np.arange(h, dtype=float)
    active = (np.minimum(y, yb) <= rows) & (rows < np.maximum(y, yb))
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = x + (rows - y) * (xb - x) / (yb - y)
    left = np.where(active, cross, np.inf).min(axis=-2)
    right = np.where(active, cross, -np.inf).max(axis=-2)
    c0 = np.maximum(np.ceil(np.clip(left, -1.0, w + 1.0)).astype(np.int64), 0)
    c1 = np.minimum(np.ceil(np.clip(right, -1.0, w + 1.0)).astype(np.int64) - 1, w - 1)
    return c0, c1


def span_counts(c0, c1, w: int, rows=None):
    """Area of the union of each candidate's spans, and its overlap with a mask.

    Parameters
    ----------
    c0, c1 : (K, P, R) int ndarrays
        P spans per candidate on each of R rows (as :func:`row_spans` gives
        them: inclusive, ``c1 < c0`` for none), columns within ``[0, w)``.
    w : int
        The image's columns.
    rows : (K, R, w) bool or uint8 ndarray, optional
        Each candidate's mask on the same rows; without it only the area is
        counted.

    Returns
    -------
    area, overlap : (K,) int64 ndarrays
        Pixels in the union, and those of them set in ``rows`` (zeros
        without it).
    """
    c0 = np.asarray(c0, np.int64)
    c1 = np.asarray(c1, np.int64)
    empty = c1 < c0
    a = np.where(empty, w + 1, c0)
    b = np.where(empty, -1, c1)          # an empty span covers nothing, ends nothing
    order = np.argsort(a, axis=1, kind="stable")
    a = np.take_along_axis(a, order, axis=1)
    b = np.take_along_axis(b, order, axis=1)
    # sorted by first column, a span adds only what lies past every earlier end
    ends = np.maximum.accumulate(b, axis=1)
    prev = np.concatenate([np.full_like(ends[:, :1], -1), ends[:, :-1]], axis=1)
    start = np.maximum(a, prev + 1)
    length = np.maximum(b - start + 1, 0)
    area = length.sum(axis=(1, 2))
    if rows is None:
        return area, np.zeros_like(area)
    cum = np.zeros(rows.shape[:2] + (w + 1,), np.int64)
    np.cumsum(rows, axis=2, dtype=np.int64, out=cum[:, :, 1:])
    k, _p, r = c0.shape
    kk = np.arange(k)[:, None, None]
    rr = np.arange(r)[None, None, :]
    hit = length > 0
    s = np.where(hit, start, 0)
    e = np.where(hit, b + 1, 0)
    overlap = (cum[kk, rr, e] - cum[kk, rr, s]).sum(axis=(1, 2))
    return area, overlap


def _chord_scale(step):
    """Radial factor giving a polygon with vertex angle step ``step`` the
    area of the curve it samples (inscribed chords lose area)."""
    step = np.maximum(np.abs(step), 1e-9)
    return np.sqrt(step / np.sin(np.minimum(step, np.pi - 1e-9)))


class SilhouetteRasterizer:
    """Binary silhouettes of the posed body at a processing scale.

    Parameters
    ----------
    camera : Camera
        The plate's (full-resolution) camera.
    body : BodyModel
    walk : WalkLine
    scale : float
        Processing scale relative to the plate (0.25: 1280×720 → 320×180).
    target_width : int, optional
        Processing width in pixels; overrides ``scale``
        (``scale = target_width / camera.width``).
    arc_points : int, optional
        Vertices per half outline of a capsule end; by default chosen from the
        body's pixel size at the walking line's origin (sagitta ≤ 0.1 px).

    Attributes
    ----------
    camera : Camera
        The processing-scale camera (``camera.scaled(scale)``).
    shape : (int, int)
        ``(h, w)`` of the processing images.
    evaluations : int
        Silhouettes drawn so far (:meth:`score` adds K, :meth:`render` 1);
        reset it freely.
    """

    def __init__(self, camera: Camera, body: BodyModel, walk: WalkLine, *,
                 scale: float = 0.25, target_width: int | None = None,
                 arc_points: int | None = None):
        if not isinstance(camera, Camera):
            raise TypeError(f"camera: expected a Camera, got {type(camera).__name__}")
        if not isinstance(body, BodyModel):
            raise TypeError(f"body: expected a BodyModel, got {type(body).__name__}")
        if not isinstance(walk, WalkLine):
            raise TypeError(f"walk: expected a WalkLine, got {type(walk).__name__}")
        if target_width is not None:
            if int(target_width) < 1:
                raise ValueError(f"target_width: expected a positive width, got {target_width!r}")
            scale = int(target_width) / camera.width
        scale = float(scale)
        if not (math.isfinite(scale) and 0.0 < scale <= 4.0):
            raise ValueError(f"scale: expected 0 < scale <= 4, got {scale!r}")
        self.full_camera = camera
        self.scale = scale
        self.camera = camera if scale == 1.0 else camera.scaled(scale)
        self.body = body
        self.walk = walk
        self.shape = (self.camera.height, self.camera.width)
        self.evaluations = 0
        self._R = self.camera.R
        self._C = self.camera.position
        self._f = self.camera.focal_px
        self._c = self.camera.principal
        # writable contiguous float64 copies for the compiled outlines
        self._R_c, self._C_c, self._c_c, self._fwd_c, self._lat_c = (
            np.array(v, dtype=float, order="C")
            for v in (self._R, self._C, self._c, walk.forward, walk.left))
        if arc_points is None:
            z = max(float(self.camera.depth(walk.origin + WORLD_UP * body.hip_height)), 0.5)
            r_px = self._f * body.thigh_radius / z
            tol = 0.3  # px; the chord-area fix halves the remaining error
            step = 2.0 * math.acos(max(1.0 - tol / max(r_px, tol), -1.0))
            arc_points = int(np.clip(math.ceil(math.pi / step) + 1, 4, 12))
        if int(arc_points) < 3:
            raise ValueError(f"arc_points: expected at least 3, got {arc_points!r}")
        self._arc = int(arc_points)
        # every outline gets the same vertex count so that they stack into one array
        self._head_n = 2 * self._arc
        self._torso_arc = self._arc
        self._t = np.linspace(0.0, 1.0, self._arc)
        self._inner = np.ones(self._arc)
        self._inner[[0, -1]] = 0.0
        th = np.arange(self._head_n) * (2.0 * np.pi / self._head_n)
        self._head_cos, self._head_sin = np.cos(th), np.sin(th)
        self._cap_index = {name: i for i, (name, *_rest) in enumerate(_CAPSULES)}
        self._cap_joints = np.array([[_point_index(a), _point_index(b)]
                                     for _n, a, b, _r in _CAPSULES])
        self._cap_radius = np.array([getattr(body, r) for *_x, r in _CAPSULES])
        self._cap_taper = np.array([body.taper(r) for *_x, r in _CAPSULES], float)

    # -- projection --------------------------------------------------------
    def _parts(self, parts):
        if parts is None:
            return PRIMITIVE_NAMES
        if isinstance(parts, str):
            parts = (parts,)
        prims = []
        for p in parts:
            if p not in PART_PRIMITIVES:
                raise ValueError(f"parts: unknown part {p!r}; expected some of {PART_NAMES}")
            prims.extend(PART_PRIMITIVES[p])
        return tuple(n for n in PRIMITIVE_NAMES if n in prims)

    def _to_cam(self, pts):
        return (pts - self._C) @ self._R.T

    def _pix(self, pc):
        z = pc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = pc[..., :2] / z[..., None] * self._f + self._c
        return uv, z

    def _with_feet(self, joints):
        """Append the feet's heel and toe points and the hands' centres.

        The forearm capsule runs on past the wrist to the middle of the hand,
        so a hanging hand is part of the arm's silhouette.
        """
        b = self.body
        f = self.walk.forward
        down = -b.foot_drop * WORLD_UP
        extra = []
        for ankle in ("ankle_l", "ankle_r"):
            a = joints[:, joint_index(ankle)]
            extra.append(a + down - b.heel_back * f)
            extra.append(a + down + b.toe_reach * f)
        for elbow, wrist in (("elbow_l", "wrist_l"), ("elbow_r", "wrist_r")):
            e, w = joints[:, joint_index(elbow)], joints[:, joint_index(wrist)]
            extra.append(w + (w - e) * (b.hand_reach / b.forearm_length))
        return np.concatenate([joints, np.stack(extra, axis=1)], axis=1)

    def _capsule_polys(self, joints, names):
        idx = np.array([self._cap_index[n] for n in names])
        ja = self._cap_joints[idx]
        jit = _load_jit()
        if jit is not None:
            # the same outlines, about 3.4x faster (to ~1e-12 px: _raster_jit.capsule_polys)
            k = joints.shape[0]
            out = np.empty((k, len(idx), 2 * self._arc, 2))
            valid = np.empty((k, len(idx)), np.bool_)
            jit.capsule_polys(np.ascontiguousarray(joints, dtype=float), ja,
                              self._cap_radius[idx], np.ascontiguousarray(self._cap_taper[idx]),
                              self._R_c, self._C_c, float(self._f), self._c_c, self._t,
                              self._inner, _MIN_DEPTH, out, valid)
            return out, valid
        ua, za = self._pix(self._to_cam(joints[:, ja[:, 0]]))
        ub, zb = self._pix(self._to_cam(joints[:, ja[:, 1]]))
        rad = self._cap_radius[idx]
        tap = self._cap_taper[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            ra = np.maximum(self._f * rad * tap[:, 0] / za, 0.0)
            rb = np.maximum(self._f * rad * tap[:, 1] / zb, 0.0)
        vec = ub - ua
        dist = np.hypot(vec[..., 0], vec[..., 1])
        safe = dist > 1e-9
        dist_s = np.where(safe, dist, 1.0)
        ux = np.where(safe, vec[..., 0] / dist_s, 1.0)[..., None]
        uy = np.where(safe, vec[..., 1] / dist_s, 0.0)[..., None]
        s = np.where(safe, (ra - rb) / dist_s, np.sign(ra - rb))
        beta = np.arccos(np.clip(s, -1.0, 1.0))[..., None]
        m = self._arc
        t = self._t
        out = np.empty(beta.shape[:-1] + (2, 2 * m))  # planar: contiguous writes
        # arc on end b: −β..β around +u; arc on end a: β..2π−β around −u.
        # Tangent points are exact; only arc interiors get the chord-area fix.
        for sl, centre, r, th, span in (
                (slice(0, m), ub, rb, beta * (2.0 * t - 1.0), 2.0 * beta),
                (slice(m, 2 * m), ua, ra, beta + (2.0 * np.pi - 2.0 * beta) * t,
                 2.0 * np.pi - 2.0 * beta)):
            g = r[..., None] * (1.0 + self._inner * (_chord_scale(span / (m - 1)) - 1.0))
            gc = g * np.cos(th)
            gs = g * np.sin(th)
            out[..., 0, sl] = centre[..., 0:1] + gc * ux - gs * uy
            out[..., 1, sl] = centre[..., 1:2] + gc * uy + gs * ux
        valid = (za > _MIN_DEPTH) & (zb > _MIN_DEPTH)
        return out.swapaxes(-1, -2), valid

    def _head_poly(self, joints):
        r = self.body.head_radius
        jit = _load_jit()
        if jit is not None:
            # the same outline, compiled (to ~1e-12 px: _raster_jit.head_polys)
            k = joints.shape[0]
            out = np.empty((k, self._head_n, 2))
            valid = np.empty(k, np.bool_)
            jit.head_polys(np.ascontiguousarray(joints, dtype=float), joint_index("head"),
                           float(r), self._R_c, self._C_c, float(self._f), self._c_c,
                           self._head_cos, self._head_sin,
                           float(_chord_scale(2.0 * np.pi / self._head_n)), _MIN_DEPTH, out,
                           valid)
            return out, valid
        c = joints[:, joint_index("head")]
        w = c - self._C
        d = np.linalg.norm(w, axis=-1)
        valid = d > r * 1.001
        d = np.maximum(d, r * 1.001)
        wn = w / d[:, None]
        # the viewing cone touches the sphere along this circle
        centre = c - (r * r / d)[:, None] * wn
        rho = r * np.sqrt(1.0 - (r / d) ** 2)
        depth = (w @ self._R[2])
        rho = rho * _chord_scale(2.0 * np.pi / self._head_n)
        e1 = np.cross(wn, WORLD_UP)
        e1 /= np.maximum(np.linalg.norm(e1, axis=-1, keepdims=True), 1e-12)
        e2 = np.cross(wn, e1)
        pts = (centre[:, None, :] + (rho[:, None] * self._head_cos)[..., None] * e1[:, None]
               + (rho[:, None] * self._head_sin)[..., None] * e2[:, None])
        uv, z = self._pix(self._to_cam(pts))
        valid &= np.all(z > _MIN_DEPTH, axis=-1) & (depth > _MIN_DEPTH)
        return uv, valid

    def _torso_poly(self, joints, pelvis_height):
        body = self.body
        f, lat = self.walk.forward, self.walk.left
        jit = _load_jit()
        if jit is not None:
            # the same outline, compiled (to ~1e-12 px: _raster_jit.torso_polys)
            k = joints.shape[0]
            out = np.empty((k, 2 * self._torso_arc, 2))
            valid = np.empty(k, np.bool_)
            ys = np.ascontiguousarray(np.broadcast_to(pelvis_height, (k,)), dtype=float)
            jit.torso_polys(np.ascontiguousarray(joints, dtype=float), joint_index("pelvis"), ys,
                            float(body.torso_length), float(body.torso_half_width),
                            float(body.torso_half_depth), float(body.torso_shear),
                            self._fwd_c, self._lat_c, self._R_c,
                            self._C_c, float(self._f), self._c_c, self._t, self._inner,
                            _MIN_DEPTH, out, valid)
            return out, valid
        pelvis = joints[:, joint_index("pelvis")]
        base = pelvis.copy()
        base[:, 1] = 0.0
        mid = pelvis + (0.5 * body.torso_length) * WORLD_UP + (0.5 * body.torso_shear) * f
        depth = (mid - self._C) @ self._R[2]
        a = np.full(depth.shape, body.torso_half_width)
        b = np.full(depth.shape, body.torso_half_depth)
        y_bot = pelvis_height
        y_top = pelvis_height + body.torso_length
        # a leaning trunk is the sheared cylinder: the top cap moved forward
        shear = body.torso_shear
        cam_y = self._C[1]
        m = self._torso_arc
        t = self._t
        inner = self._inner
        out = []
        valid = depth > _MIN_DEPTH
        for top, y, shift in ((True, y_top, shear), (False, y_bot, 0.0)):
            b0 = base + np.asarray(shift)[..., None] * f if top else base
            delta = b0 - self._C
            # generator lines: the side points whose normal is perpendicular to the ray
            A = (delta @ lat) / a
            B = (delta @ f) / b
            rho = np.hypot(A, B)
            valid = valid & (rho > 1.0 + 1e-9)
            theta0 = np.arctan2(B, A)
            gamma = np.arccos(-1.0 / np.maximum(rho, 1.0 + 1e-9))
            # a cap's near arc bounds the outline when the camera is on the cap's
            # far side of its plane (seen from below for the top), else its far arc
            near = 2.0 * np.pi - 2.0 * gamma
            if top:
                start, span = theta0 - gamma, np.where(cam_y < y, -near, 2.0 * gamma)
            else:
                start, span = theta0 + gamma, np.where(cam_y > y, near, -2.0 * gamma)
            phi = start[:, None] + span[:, None] * t
            g = 1.0 + inner * (_chord_scale(span / (m - 1))[:, None] - 1.0)
            pts = (b0[:, None, :]
                   + (a[:, None] * g * np.cos(phi))[..., None] * lat
                   + (b[:, None] * g * np.sin(phi))[..., None] * f
                   + np.broadcast_to(y, a.shape)[:, None, None] * WORLD_UP)
            out.append(pts)
        uv, z = self._pix(self._to_cam(np.concatenate(out, axis=1)))
        valid &= np.all(z > _MIN_DEPTH, axis=-1)
        return uv, valid

    def polygons(self, params, *, parts=None, degrees: bool = True):
        """Outline polygons of the primitives, in processing-scale pixels.

        Parameters
        ----------
        params : (K, 9) or (9,) array_like
            Parameter rows (angles in degrees unless ``degrees=False``).
        parts : sequence of str, optional
            Part groups to include (``"head", "torso", "arm_l", "arm_r",
            "leg_l", "leg_r"``); all by default.

        Returns
        -------
        polys : (K, P, V, 2) float ndarray
            One convex polygon of V vertices per selected primitive (P of
            them, in :data:`PRIMITIVE_NAMES` order), the primitive's exact
            outline (arcs sampled with the chord-area correction).
        valid : (K,) bool ndarray
            False where part of the model is behind the camera (such a
            candidate draws nothing).
        names : tuple of str
            The P primitive names.
        """
        q = _as_params(params)
        names = self._parts(parts)
        pose = forward_kinematics(self.body, self.walk, q, degrees=degrees)
        joints = self._with_feet(pose.joints)
        valid = np.all(np.isfinite(q), axis=1)
        by_name = {}
        cap_names = [n for n in names if n in self._cap_index]
        if cap_names:
            cp, cv = self._capsule_polys(joints, cap_names)
            for j, name in enumerate(cap_names):
                by_name[name] = cp[:, j]
            valid &= np.all(cv, axis=1)
        if "head" in names:
            by_name["head"], hv = self._head_poly(joints)
            valid &= hv
        if "torso" in names:
            by_name["torso"], tv = self._torso_poly(joints, pose.pelvis_height)
            valid &= tv
        polys = np.stack([by_name[n] for n in names], axis=1)
        valid &= np.all(np.isfinite(polys), axis=(1, 2, 3))
        return polys, valid, names

    def _clipped(self, polys, valid):
        """C-contiguous float64 outlines, invalid candidates zeroed, coordinates
        clipped to ±_COORD_LIMIT (both counting paths get the same numbers)."""
        flat = np.array(polys, dtype=float, order="C")
        if not valid.all():
            flat[~valid] = 0.0
        np.clip(flat, -_COORD_LIMIT, _COORD_LIMIT, out=flat)
        return flat

    # -- drawing -------------------------------------------------------------
    def render(self, params_row, *, parts=None, degrees: bool = True) -> np.ndarray:
        """Silhouette of one pose.

        Parameters
        ----------
        params_row : (9,) array_like
        parts : sequence of str, optional
            Part groups to draw (all by default).

        Returns
        -------
        (h, w) uint8 ndarray
            1 inside the model silhouette, 0 outside.
        """
        q = np.asarray(params_row, dtype=float)
        if q.shape != (9,):
            raise ValueError(f"params_row: expected shape (9,), got {q.shape}")
        polys, valid, _names = self.polygons(q, parts=parts, degrees=degrees)
        self.evaluations += 1
        if not valid[0]:
            return np.zeros(self.shape, np.uint8)
        return self._paint(self._clipped(polys, valid)[0], self.shape)

    @staticmethod
    def _paint(polys, shape) -> np.ndarray:
        """The union of P outlines ``(P, V, 2)`` as a uint8 image of ``shape``."""
        h, w = shape
        c0, c1 = row_spans(polys, h, w)
        # +1 at each span's first column, -1 past its last, summed along the row
        edges = np.zeros((h, w + 1), np.int32)
        rows = np.broadcast_to(np.arange(h), c0.shape)
        hit = c1 >= c0
        np.add.at(edges, (rows[hit], c0[hit]), 1)
        np.add.at(edges, (rows[hit], c1[hit] + 1), -1)
        return (np.cumsum(edges[:, :w], axis=1) > 0).astype(np.uint8)

    def render_parts(self, params_row, *, degrees: bool = True) -> dict:
        """Silhouette of each part group of one pose.

        Returns
        -------
        dict
            ``{part: (h, w) bool ndarray}`` for every name in
            :data:`walkswap.body.PART_NAMES`.
        """
        return {p: self.render(params_row, parts=(p,), degrees=degrees).astype(bool)
                for p in PART_NAMES}

    def score(self, params, matte, *, parts=None, degrees: bool = True) -> np.ndarray:
        """Overlap counts of K candidate poses against one matte.

        Parameters
        ----------
        params : (K, 9) or (9,) array_like
            Candidate parameter rows.
        matte : (h, w) bool ndarray
            The person region S at the processing scale (see
            :meth:`downscale_matte`).
        parts : sequence of str, optional
            Draw only these part groups (e.g. ``("torso", "head")`` for the
            body-position step); all by default.

        Returns
        -------
        (K, 3) int64 ndarray
            Columns ``(|S∩M|, |S|, |M|)``: overlap, matte area, model area
            in processing pixels.  A candidate with part of the body behind
            the camera, or entirely outside the image, has ``|M| = 0``.
        """
        m = np.asarray(matte)
        if m.shape != self.shape:
            raise ValueError(f"matte: expected shape {self.shape} (processing scale), "
                             f"got {m.shape}")
        q = _as_params(params)
        return self.score_frames(q, np.zeros(q.shape[0], int), m[None], parts=parts,
                                 degrees=degrees)

    def score_frames(self, params, which, mattes, *, parts=None,
                     degrees: bool = True) -> np.ndarray:
        """Overlap counts of M candidate poses, each against its own matte.

        The whole-sequence searches evaluate a few candidates in every frame;
        projecting them all at once and drawing each against its frame's
        matte avoids a projection call per frame.

        Parameters
        ----------
        params : (M, 9) array_like
            Candidate rows.
        which : (M,) array_like of int
            Index into ``mattes`` of each candidate's matte.
        mattes : (N, h, w) bool ndarray
            Mattes at the processing scale.

        Returns
        -------
        (M, 3) int64 ndarray
            ``(|S∩M|, |S|, |M|)`` per candidate, as :meth:`score`.
        """
        ms = np.asarray(mattes)
        if ms.ndim != 3 or ms.shape[1:] != self.shape:
            raise ValueError(f"mattes: expected (N, {self.shape[0]}, {self.shape[1]}), "
                             f"got {ms.shape}")
        m8 = np.ascontiguousarray(ms if ms.dtype == np.bool_ else ms != 0).view(np.uint8)
        which = np.asarray(which, dtype=int)
        q = _as_params(params)
        k = q.shape[0]
        if which.shape != (k,):
            raise ValueError(f"which: expected {k} matte indices, got shape {which.shape}")
        if k and (which.min() < 0 or which.max() >= len(m8)):
            raise ValueError(f"which: expected indices into the {len(m8)} mattes, got "
                             f"{which.min()}..{which.max()}")
        areas = np.zeros(len(m8), np.int64)
        for i in np.unique(which).tolist():
            areas[i] = cv2.countNonZero(m8[i])
        out = np.zeros((k, 3), np.int64)
        out[:, 1] = areas[which]
        jit = _load_jit()
        h, w = self.shape
        for start in range(0, k, _CHUNK):
            stop = min(start + _CHUNK, k)
            polys, valid, _names = self.polygons(q[start:stop], parts=parts,
                                                 degrees=degrees)
            flat = self._clipped(polys, valid)
            if jit is not None:
                _score_threaded(jit, flat, ~valid, which[start:stop], m8, out[start:stop])
                continue
            for s0 in range(0, stop - start, _NUMPY_CHUNK):
                s1 = min(s0 + _NUMPY_CHUNK, stop - start)
                c0, c1 = row_spans(flat[s0:s1], h, w)
                c1[~valid[s0:s1]] = -1
                area, overlap = span_counts(c0, c1, w, m8[which[start + s0:start + s1]])
                out[start + s0:start + s1, 2] = area
                out[start + s0:start + s1, 0] = overlap
        self.evaluations += k
        return out

    def visible_fraction(self, params, *, degrees: bool = True) -> np.ndarray:
        """Share of each pose's silhouette that lies inside the picture.

        The silhouette is drawn without the image's clipping (on a canvas
        that holds the whole body, wherever it is) and its pixels inside the
        processing image are counted: 1 for a body wholly in the picture,
        0.3 for one with 70 % of its silhouette past the image border.

        Parameters
        ----------
        params : (K, 9) or (9,) array_like

        Returns
        -------
        (K,) float ndarray
            In [0, 1]; NaN for rows that are not finite, have part of the
            body behind the camera, or draw nothing.
        """
        q = _as_params(params)
        h, w = self.shape
        out = np.full(q.shape[0], np.nan)
        for start in range(0, q.shape[0], _CHUNK):
            polys, valid, _names = self.polygons(q[start:start + _CHUNK], degrees=degrees)
            for i in np.flatnonzero(valid):
                pts = polys[i].reshape(-1, 2)
                if np.abs(pts).max() > _COORD_LIMIT:
                    continue
                x0 = int(math.floor(min(pts[:, 0].min(), 0.0))) - 2
                y0 = int(math.floor(min(pts[:, 1].min(), 0.0))) - 2
                x1 = int(math.ceil(max(pts[:, 0].max(), w - 1.0))) + 3
                y1 = int(math.ceil(max(pts[:, 1].max(), h - 1.0))) + 3
                # the spans on a canvas holding the whole body, then clipped to the picture
                c0, c1 = row_spans((polys[i] - [x0, y0])[None], y1 - y0, x1 - x0)
                total = span_counts(c0, c1, x1 - x0)[0][0]
                if total:
                    rows = slice(-y0, -y0 + h)
                    inside = span_counts(np.maximum(c0[..., rows], -x0),
                                         np.minimum(c1[..., rows], -x0 + w - 1), x1 - x0)[0][0]
                    out[start + i] = inside / total
        self.evaluations += q.shape[0]
        return out

    # -- mattes --------------------------------------------------------------
    def downscale_matte(self, matte) -> np.ndarray:
        """A plate-resolution matte at the processing scale.

        Area average over each processing pixel's footprint, then ``≥ 0.5``:
        a pixel is "person" where at least half of it is, the same rule as a
        model pixel whose centre lies inside the outline.

        Parameters
        ----------
        matte : (H, W) bool ndarray
            At the plate camera's resolution.

        Returns
        -------
        (h, w) bool ndarray
        """
        m = np.asarray(matte)
        full = (self.full_camera.height, self.full_camera.width)
        if m.shape != full:
            raise ValueError(f"matte: expected shape {full} (the plate's), got {m.shape}")
        if self.camera is self.full_camera:
            return m.astype(bool)
        h, w = self.shape
        small = cv2.resize(m.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
        return small >= 0.5
