"""Fast silhouette rasterizer of the standard body (docs/design.md §3–§4).

The matcher's hot loop scores thousands of candidate poses against one
matte.  :class:`SilhouetteRasterizer` does it in two stages:

1. numpy, vectorised over all K candidates and all primitives at once:
   forward kinematics, projection, and one convex outline polygon per
   primitive (fixed-point pixel coordinates);
2. a Python loop over candidates that only calls OpenCV:
   ``cv2.fillConvexPoly`` per primitive into one reused buffer, then counts
   inside the silhouette's bounding box and clears that box again.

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
so a model pixel is set where its centre lies inside the outline.  OpenCV
also paints every pixel its polygon edges pass through, which grows shapes by
about half a pixel; the outlines are shrunk by that amount first (measured:
unbiased areas from a radius of 2 px up).

Notation (docs/design.md §4): S is the person region (the matte), M the model
silhouette.  :meth:`SilhouetteRasterizer.score` returns the columns
``(|S∩M|, |S|, |M|)`` = (overlap, matte area, model area), as
:func:`walkswap.match.energy.e_model_from_counts` expects.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from walkswap.body.kinematics import _as_params, forward_kinematics, joint_index
from walkswap.body.model import JOINT_NAMES, PART_NAMES, BodyModel
from walkswap.camera import WORLD_UP, Camera, WalkLine

__all__ = ["SilhouetteRasterizer", "PRIMITIVE_NAMES", "PART_PRIMITIVES"]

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

_SHIFT = 8                       # fixed-point fraction bits for OpenCV
_ONE = float(1 << _SHIFT)
_DILATION_PX = 0.5               # OpenCV's polygon growth, see module docstring
_COORD_LIMIT = 1.0e5             # keeps fixed-point coordinates inside int32
_MIN_DEPTH = 1e-3                # m; closer points count as behind the camera
_CHUNK = 4096                    # candidates projected per numpy batch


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
        self._buf = np.zeros(self.shape, np.uint8)
        self._R = self.camera.R
        self._C = self.camera.position
        self._f = self.camera.focal_px
        self._c = self.camera.principal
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
        ua, za = self._pix(self._to_cam(joints[:, ja[:, 0]]))
        ub, zb = self._pix(self._to_cam(joints[:, ja[:, 1]]))
        rad = self._cap_radius[idx]
        tap = self._cap_taper[idx]
        with np.errstate(divide="ignore", invalid="ignore"):
            ra = np.maximum(self._f * rad * tap[:, 0] / za - _DILATION_PX, 0.0)
            rb = np.maximum(self._f * rad * tap[:, 1] / zb - _DILATION_PX, 0.0)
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
        # shrink by OpenCV's growth, converted to metres at the head's depth
        rho = np.maximum(rho * _chord_scale(2.0 * np.pi / self._head_n)
                         - _DILATION_PX * np.maximum(depth, _MIN_DEPTH) / self._f, 0.0)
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
        pelvis = joints[:, joint_index("pelvis")]
        base = pelvis.copy()
        base[:, 1] = 0.0
        # shrink the cylinder by OpenCV's growth, in metres at the torso's depth
        mid = pelvis + (0.5 * body.torso_length) * WORLD_UP + (0.5 * body.torso_shear) * f
        depth = (mid - self._C) @ self._R[2]
        eps = _DILATION_PX * np.maximum(depth, _MIN_DEPTH) / self._f
        a = np.maximum(body.torso_half_width - eps, 1e-4)
        b = np.maximum(body.torso_half_depth - eps, 1e-4)
        y_bot = pelvis_height + eps
        y_top = pelvis_height + body.torso_length - eps
        # a leaning trunk is the sheared cylinder: the top cap moved forward
        shear = body.torso_shear * (y_top - pelvis_height) / max(body.torso_length, 1e-9)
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
            them, in :data:`PRIMITIVE_NAMES` order).  Already shrunk by OpenCV's half-pixel
            growth, i.e. meant for ``cv2.fillConvexPoly``.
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

    def _fixed_point(self, polys, valid):
        """Fixed-point int32 polygons and (x0, y0, x1, y1) bounding boxes."""
        h, w = self.shape
        k = polys.shape[0]
        flat = np.array(polys, dtype=float, order="C").reshape(k, -1, 2)
        if not valid.all():
            flat[~valid] = 0.0
        np.clip(flat, -_COORD_LIMIT, _COORD_LIMIT, out=flat)
        # OpenCV may paint up to a pixel beyond the vertices (edge lines)
        # (reducing over a middle axis with an inner axis of 2 is ten times slower)
        planar = np.ascontiguousarray(flat.transpose(0, 2, 1))
        lo = np.floor(planar.min(axis=2)).astype(int) - 2
        hi = np.ceil(planar.max(axis=2)).astype(int) + 3
        np.multiply(flat, _ONE, out=flat)
        np.rint(flat, out=flat)
        fixed = flat.astype(np.int32).reshape(polys.shape)
        box = np.empty((k, 4), int)
        box[:, 0] = np.clip(lo[:, 0], 0, w)
        box[:, 1] = np.clip(lo[:, 1], 0, h)
        box[:, 2] = np.clip(hi[:, 0], 0, w)
        box[:, 3] = np.clip(hi[:, 1], 0, h)
        empty = (box[:, 2] <= box[:, 0]) | (box[:, 3] <= box[:, 1]) | ~valid
        box[empty] = 0
        return fixed, box, empty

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
        fixed, _box, empty = self._fixed_point(polys, valid)
        out = np.zeros(self.shape, np.uint8)
        self.evaluations += 1
        if not empty[0]:
            for poly in fixed[0]:
                cv2.fillConvexPoly(out, poly, 1, cv2.LINE_8, _SHIFT)
        return out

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
        areas = np.array([cv2.countNonZero(m) for m in m8], np.int64)
        out = np.zeros((k, 3), np.int64)
        out[:, 1] = areas[which]
        buf = self._buf
        fcp = cv2.fillConvexPoly
        cnz = cv2.countNonZero
        line8 = cv2.LINE_8
        wl = which.tolist()
        for start in range(0, k, _CHUNK):
            polys, valid, _names = self.polygons(q[start:start + _CHUNK], parts=parts,
                                                 degrees=degrees)
            fixed, box, empty = self._fixed_point(polys, valid)
            boxes = box.tolist()
            skip = empty.tolist()
            for i in range(fixed.shape[0]):
                if skip[i]:
                    continue
                for poly in fixed[i]:
                    fcp(buf, poly, 1, line8, _SHIFT)
                x0, y0, x1, y1 = boxes[i]
                roi = buf[y0:y1, x0:x1]
                row = out[start + i]
                row[2] = cnz(roi)
                row[0] = cnz(roi & m8[wl[start + i], y0:y1, x0:x1])
                roi.fill(0)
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
                buf = np.zeros((y1 - y0, x1 - x0), np.uint8)
                shifted = np.rint((polys[i] - [x0, y0]) * _ONE).astype(np.int32)
                for poly in shifted:
                    cv2.fillConvexPoly(buf, poly, 1, cv2.LINE_8, _SHIFT)
                total = cv2.countNonZero(buf)
                if total:
                    inside = cv2.countNonZero(buf[-y0:-y0 + h, -x0:-x0 + w])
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
