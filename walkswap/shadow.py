"""Contact shadow: a soft darkening of the ground under the avatar's feet.

The plate's walker was removed, and with it any shadow it cast; an avatar
laid over the clean plate without one seems to float.  This module makes a
soft contact shadow from the posed avatar itself, the kind of ambient
occlusion a person's feet and legs leave on the floor under diffuse light:

1. The avatar is posed (its rig meshes, as the renderer poses them) and
   looked at from below: for every cell of a grid on the ground plane
   ``y = 0`` it finds the *lowest* height of avatar geometry straight above
   it, in height bands (from points on the surface no further apart than a
   cell, so that every cell under the avatar sees one).
2. The cells of each band are blurred by a radius that grows with the
   height (``radius_m + spread * h``) and weighted by a fade with height
   (``exp(-h / falloff_m)``); the bands combine as independent occluders,
   ``1 - prod(1 - w_k * blur_k)``.  A planted foot gives a dense, tight
   shadow; a swinging foot a fainter, wider one; a knee half a metre up
   next to nothing.
3. The ground grid is looked up through the camera for every plate pixel
   whose ray meets the ground (``Camera.unproject_to_plane``), so the shadow
   is foreshortened exactly like the floor.

The result is a density in 0..1 per pixel; the composite multiplies the clean
plate by ``1 - strength * density`` before laying the avatar over it, and the
occlusion mask still wins: the plate's objects in front of the walker are
drawn back unshadowed (:func:`walkswap.composite.composite_frame`).

Everything is in world metres; grids are a few hundred cells across, so a
frame costs a few milliseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ShadowOptions", "ContactShadow", "contact_shadow"]

#: Height bands (fractions of the highest band's top, squared spacing: fine
#: near the ground, where the shadow changes fastest).
_N_BANDS = 8
#: Densities below this are cut to 0 (under half a code value even at full strength).
_MIN_DENSITY = 1.0 / 512.0


@dataclass(frozen=True)
class ShadowOptions:
    """Shape of the contact shadow (world metres).

    Attributes
    ----------
    strength : float
        Darkening where the density is 1: the plate is multiplied by
        ``1 - strength`` there (0 .. 1; default 0.6).
    radius_m : float
        Blur (Gaussian sigma) of the shadow of geometry touching the ground
        (default 0.05 m).
    spread : float
        Growth of the blur with the height of the geometry: sigma =
        ``radius_m + spread * height`` (default 1.0).
    falloff_m : float
        Height at which a band's weight has fallen to 1/e (default 0.25 m);
        geometry above 3 x ``falloff_m`` (weight 5 %) casts nothing.
    """

    strength: float = 0.6
    radius_m: float = 0.05
    spread: float = 1.0
    falloff_m: float = 0.25

    def __post_init__(self):
        for name in ("strength", "radius_m", "spread", "falloff_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                raise ValueError(f"{name}: expected a finite number, got {value!r}")
        if not 0.0 <= self.strength <= 1.0:
            raise ValueError(f"strength: expected 0 to 1, got {self.strength!r}")
        if not 0.001 <= self.radius_m <= 1.0:
            raise ValueError(f"radius_m: expected 0.001 to 1 m, got {self.radius_m!r}")
        if not 0.0 <= self.spread <= 5.0:
            raise ValueError(f"spread: expected 0 to 5, got {self.spread!r}")
        if not 0.005 <= self.falloff_m <= 2.0:
            raise ValueError(f"falloff_m: expected 0.005 to 2 m, got {self.falloff_m!r}")

    @property
    def max_height_m(self) -> float:
        """Geometry above this height casts no shadow."""
        return 3.0 * self.falloff_m

    def band_edges(self) -> np.ndarray:
        """(N + 1,) band boundaries in metres, 0 to :attr:`max_height_m`."""
        return self.max_height_m * (np.arange(_N_BANDS + 1) / _N_BANDS) ** 2


class ContactShadow:
    """The contact shadow of one rig posed along one track.

    Parameters
    ----------
    rig : walkswap.avatar.Rig
    track : walkswap.tracks.PoseTrack
    options : ShadowOptions, optional
    width, height : int, optional
        Output size; default the tracked camera's (a different size must keep
        its aspect ratio, as for :class:`walkswap.avatar.AvatarRenderer`).

    Notes
    -----
    Row indices (0 .. N-1) of the track, not plate frame numbers, as for the
    renderer.  Unfitted (NaN) rows have no shadow.
    """

    def __init__(self, rig, track, *, options: ShadowOptions | None = None, width=None,
                 height=None):
        self.rig = rig
        self.track = track
        self.options = options if options is not None else ShadowOptions()
        if not isinstance(self.options, ShadowOptions):
            raise TypeError(f"options: expected ShadowOptions, got "
                            f"{type(self.options).__name__}")
        cam = track.setup.camera
        if width is not None or height is not None:
            w = cam.width if width is None else int(width)
            factor = w / cam.width
            h = round(cam.height * factor) if height is None else int(height)
            if abs(cam.height * factor - h) > 0.5:
                raise ValueError(f"width, height: {w}x{h} does not have the aspect ratio of "
                                 f"the tracked camera ({cam.width}x{cam.height})")
            if (w, h) != (cam.width, cam.height):
                cam = cam.scaled(factor)
        self.camera = cam
        opt = self.options
        self.cell_m = 0.4 * opt.radius_m   # 2.5 cells per sigma of the sharpest band
        self._edges = opt.band_edges()
        centres = 0.5 * (self._edges[:-1] + self._edges[1:])
        self._sigmas = opt.radius_m + opt.spread * centres
        self._weights = np.exp(-centres / opt.falloff_m)
        self._points = None     # per part: surface points in the part frame
        self._locals = None
        self._ground = None     # (X, Z) world ground point of every pixel

    # -- set-up ---------------------------------------------------------------------
    def _prepare(self, transforms) -> None:
        from trimesh import remesh

        locals_ = [local for _p, _r, local in transforms]
        if self._points is not None and all(np.allclose(a, b, atol=1e-12)
                                            for a, b in zip(self._locals, locals_)):
            return
        # The surface as points no further apart than a grid cell (the
        # vertices and face centres of the mesh subdivided to that edge
        # length), in the part's frame with its scaling applied.  Every cell
        # under the avatar then receives a point of the surface above it.
        points = []
        for part, _rigid, local in transforms:
            verts = np.ascontiguousarray(part.mesh.vertices, float)
            faces = np.ascontiguousarray(part.mesh.faces, np.int64)
            key = _key(verts, faces, np.asarray(local, float), self.cell_m)
            found = _SURFACES.get(key)
            if found is None:
                v = verts @ local[:3, :3].T + local[:3, 3]
                f = faces
                if len(f):
                    v, f = remesh.subdivide_to_size(v, f, max_edge=self.cell_m)
                    v = np.concatenate([v, v[f].mean(axis=1)])
                v = np.asarray(v, np.float32)
                corners = np.array([[x, y, z] for x in (v[:, 0].min(), v[:, 0].max())
                                    for y in (v[:, 1].min(), v[:, 1].max())
                                    for z in (v[:, 2].min(), v[:, 2].max())]) if len(v) else v
                v.flags.writeable = False
                found = _SURFACES.put(key, (v, corners))
            points.append(found)
        self._points, self._locals = points, locals_

    def _ground_points(self):
        if self._ground is None:
            cam = self.camera
            key = _key(np.array([cam.width, cam.height, cam.focal_px], float), cam.principal,
                       cam.position, cam.look_at)
            self._ground = _GROUNDS.get(key)
            if self._ground is None:
                ys, xs = np.mgrid[0:cam.height, 0:cam.width].astype(np.float64)
                g = cam.unproject_to_plane(np.stack([xs, ys], axis=-1), 0.0)
                X = g[..., 0].astype(np.float32)
                Z = g[..., 2].astype(np.float32)
                # rays above the horizon meet no ground: far outside any grid
                X[~np.isfinite(X)] = np.float32(1e9)
                Z[~np.isfinite(Z)] = np.float32(1e9)
                X.flags.writeable = Z.flags.writeable = False
                self._ground = _GROUNDS.put(key, (X, Z))
        return self._ground

    # -- per frame ------------------------------------------------------------------
    def ground_density(self, frame_index: int):
        """The shadow on the ground grid: ``(density, x0, z0, cell_m)`` or None.

        ``density[j, i]`` is the shadow at world ``(x0 + i * cell_m, 0,
        z0 + j * cell_m)``; None where the row is unfitted or no geometry is
        low enough to cast a shadow.
        """
        from walkswap.avatar.pose import part_transforms

        transforms = part_transforms(self.rig, self.track, frame_index)
        if transforms is None:
            return None
        self._prepare(transforms)
        top = self._edges[-1]
        low = []
        for (pts, corners), (_part, rigid, _local) in zip(self._points, transforms):
            # a part wholly above the shadow-casting heights (its box says so)
            # costs nothing
            if not len(pts) or (corners @ rigid[1, :3] + rigid[1, 3]).min() >= top:
                continue
            w = pts @ rigid[:3, :3].T.astype(np.float32) + rigid[:3, 3].astype(np.float32)
            low.append(w[w[:, 1] < top])
        low = np.concatenate(low) if low else np.zeros((0, 3), np.float32)
        if not len(low):
            return None
        # band k holds heights h_k <= h < h_(k+1); the edges grow as k squared
        band = np.minimum(np.sqrt(np.maximum(low[:, 1], 0.0) / top) * len(self._weights),
                          len(self._weights) - 1).astype(np.uint8)
        cell = self.cell_m
        margin = 3.0 * float(self._sigmas[band.max()]) + 2 * cell
        lo = low[:, [0, 2]].min(axis=0) - margin
        hi = low[:, [0, 2]].max(axis=0) + margin
        x0, z0 = float(lo[0]), float(lo[1])
        nx = int(math.ceil((hi[0] - lo[0]) / cell)) + 1
        nz = int(math.ceil((hi[1] - lo[1]) / cell)) + 1
        ix = np.rint((low[:, 0] - x0) / cell).astype(np.intp)
        iz = np.rint((low[:, 2] - z0) / cell).astype(np.intp)
        # the lowest band with geometry above each cell
        label = np.full(nz * nx, 255, np.uint8)
        np.minimum.at(label, iz * nx + ix, band)
        label = label.reshape(nz, nx)
        keep = np.ones((nz, nx), np.float32)
        for k in np.unique(label):
            if k == 255:
                continue
            blurred = _blur((label == k).astype(np.float32), float(self._sigmas[k]) / cell)
            keep *= 1.0 - np.float32(self._weights[k]) * blurred
        dens = 1.0 - keep
        # the wide bands' faint tails would reach metres away: cut them where
        # they could not change a code value, so the shadow ends somewhere
        dens[dens < _MIN_DENSITY] = 0.0
        return dens, x0, z0, cell

    def density(self, frame_index: int) -> np.ndarray:
        """The shadow density seen through the camera: (H, W) float32 in 0..1."""
        import cv2

        cam = self.camera
        out = np.zeros((cam.height, cam.width), np.float32)
        g = self.ground_density(frame_index)
        if g is None:
            return out
        dens, x0, z0, cell = g
        # look up only where there is a shadow
        rows = np.flatnonzero((dens > 0).any(axis=1))
        cols = np.flatnonzero((dens > 0).any(axis=0))
        if rows.size == 0:
            return out
        dens = dens[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
        x0 += cols[0] * cell
        z0 += rows[0] * cell
        nz, nx = dens.shape
        X, Z = self._ground_points()
        # only the pixels whose ground point can fall on the grid
        x1, z1 = x0 + nx * cell, z0 + nz * cell
        corners = np.array([[x0, 0.0, z0], [x1, 0.0, z0], [x0, 0.0, z1], [x1, 0.0, z1]])
        uv = cam.project(corners)
        if np.all(np.isfinite(uv)):
            c0 = int(np.clip(np.floor(uv[:, 0].min()) - 1, 0, cam.width))
            c1 = int(np.clip(np.ceil(uv[:, 0].max()) + 2, 0, cam.width))
            r0 = int(np.clip(np.floor(uv[:, 1].min()) - 1, 0, cam.height))
            r1 = int(np.clip(np.ceil(uv[:, 1].max()) + 2, 0, cam.height))
        else:   # the grid reaches behind the camera: look everywhere
            c0, c1, r0, r1 = 0, cam.width, 0, cam.height
        if c1 <= c0 or r1 <= r0:
            return out
        mx = (X[r0:r1, c0:c1] - np.float32(x0)) / np.float32(cell)
        mz = (Z[r0:r1, c0:c1] - np.float32(z0)) / np.float32(cell)
        out[r0:r1, c0:c1] = cv2.remap(dens.astype(np.float32), mx, mz, cv2.INTER_LINEAR,
                                      borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)
        np.clip(out, 0.0, 1.0, out=out)
        return out

    def render(self, frame_index: int) -> np.ndarray:
        """The shadow to multiply onto the plate: ``strength * density``, (H, W) float32.

        The composite draws ``plate * (1 - shadow)`` under the avatar.
        """
        return np.float32(self.options.strength) * self.density(frame_index)


class _Memo:
    """A few values by key, for the process: the last ``size`` put."""

    def __init__(self, size: int):
        import collections

        self.size = size
        self.items = collections.OrderedDict()

    def get(self, key):
        return self.items.get(key)

    def put(self, key, value):
        self.items[key] = value
        while len(self.items) > self.size:
            self.items.popitem(last=False)
        return value


#: For the process, so that a ``--jobs`` worker's composite chunks share them
#: (0.4 s a chunk at 1280x720): each part's subdivided surface points (by its
#: mesh, its scaling and the grid cell) and every pixel's ground point (by
#: the camera).  Read only.
_SURFACES = _Memo(64)
_GROUNDS = _Memo(2)


def _key(*arrays) -> str:
    import hashlib

    h = hashlib.sha1()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def contact_shadow(rig, track, frame_index: int, *, options: ShadowOptions | None = None,
                   width=None, height=None) -> np.ndarray:
    """The contact shadow of one track row: ``strength * density``, (H, W) float32.

    See :class:`ContactShadow`; use the class for a sequence (it keeps the
    subdivided meshes and the per-pixel ground points between frames).
    """
    return ContactShadow(rig, track, options=options, width=width,
                         height=height).render(frame_index)


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian blur with zero outside, clipped to 0..1; wide blurs on a reduced grid."""
    import cv2

    h, w = image.shape
    f = int(sigma // 3)
    if f >= 2 and h >= 4 * f and w >= 4 * f:
        # box-reduce by an exact factor (zero padding), blur, interpolate back
        hp, wp = -(-h // f) * f, -(-w // f) * f
        padded = np.zeros((hp, wp), np.float32)
        padded[:h, :w] = image
        small = cv2.resize(padded, (wp // f, hp // f), interpolation=cv2.INTER_AREA)
        small = cv2.GaussianBlur(small, (0, 0), sigmaX=sigma / f, sigmaY=sigma / f,
                                 borderType=cv2.BORDER_CONSTANT)
        out = cv2.resize(small, (wp, hp), interpolation=cv2.INTER_LINEAR)[:h, :w]
    else:
        out = cv2.GaussianBlur(image, (0, 0), sigmaX=sigma, sigmaY=sigma,
                               borderType=cv2.BORDER_CONSTANT)
    return np.clip(out, 0.0, 1.0)
