"""Rendering the posed avatar through the tracked camera (pyrender, offscreen).

Outputs per frame (DESIGN.md §9): premultiplied linear RGBA and depth in
metres along the camera's optical axis (``inf`` where the avatar is not).
Edges are antialiased by supersampling: each frame is drawn ``antialias``
times larger without multisampling and box filtered in linear light, so that
alpha is the exact fraction of sub-samples that see the avatar and depth is
finite exactly where alpha > 0.

The tracked camera follows OpenCV (x right, y down, z forward); the
conversion to OpenGL's camera axes happens here only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from walkswap.avatar import gl as _gl
from walkswap.avatar.pose import part_transforms
from walkswap.camera import Camera
from walkswap.errors import InputError, RenderError

__all__ = ["Light", "Lighting", "default_lighting", "AvatarRenderer", "render_avatar",
           "render_sequence"]

_ZNEAR, _ZFAR = 0.05, 1000.0
#: 8-bit colour from pyrender's shader (gamma 1/2.2) back to linear.
_DECODE = ((np.arange(256, dtype=np.float64) / 255.0) ** 2.2).astype(np.float32)
_SMOOTH_ANGLE = math.radians(35.0)  # creases sharper than this keep hard normals


@dataclass(frozen=True)
class Light:
    """A directional light.

    Attributes
    ----------
    direction : (3,) tuple
        World direction the light travels (from the light towards the scene).
    intensity : float
        pyrender units (lux-like); 1 to 4 is a usual range.
    color : (3,) tuple
        Linear RGB.
    """

    direction: tuple
    intensity: float
    color: tuple = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Lighting:
    """Directional lights plus ambient light (linear RGB)."""

    lights: tuple
    ambient: tuple = (0.25, 0.25, 0.25)


def default_lighting(camera: Camera) -> Lighting:
    """A key, a fill and a rim light placed relative to the camera.

    Key from above-left of the camera and a little in front of the subject,
    a cooler, weaker fill from the right, and a rim from behind that
    separates the silhouette from the plate.
    """
    to_world = camera.R.T  # OpenCV camera axes (right, down, forward) -> world

    def d(x, y, z):
        v = to_world @ np.array([x, y, z], float)
        return tuple(float(c) for c in v / np.linalg.norm(v))

    return Lighting(lights=(Light(d(0.55, 0.9, 0.55), 3.0, (1.0, 0.96, 0.9)),
                            Light(d(-0.8, 0.35, 0.5), 1.2, (0.85, 0.92, 1.0)),
                            Light(d(-0.2, 0.6, -1.0), 1.6, (1.0, 1.0, 1.0))),
                    ambient=(0.22, 0.23, 0.25))


def _rgb(value, name):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value, value, value)
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ValueError(f"{name}: expected a non-negative number or [r, g, b], got {value!r}")
    return tuple(float(c) for c in arr)


def _lighting(lights, camera) -> Lighting:
    if lights is None:
        return default_lighting(camera)
    if isinstance(lights, Lighting):
        return lights
    if not isinstance(lights, Mapping):
        raise ValueError("lights: expected a Lighting, a mapping {'ambient': .., 'lights': "
                         "[{'direction': .., 'intensity': .., 'color': ..}]} or None, "
                         f"got {type(lights).__name__}")
    unknown = set(lights) - {"ambient", "lights"}
    if unknown:
        raise ValueError(f"lights: unknown key(s) {sorted(unknown)}; expected 'ambient', 'lights'")
    out = []
    for k, entry in enumerate(lights.get("lights", [])):
        name = f"lights['lights'][{k}]"
        if not isinstance(entry, Mapping) or "direction" not in entry:
            raise ValueError(f"{name}: expected a mapping with 'direction' and 'intensity'")
        d = np.asarray(entry["direction"], dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
            raise ValueError(f"{name}['direction']: expected a non-zero [x, y, z]")
        inten = float(entry.get("intensity", 1.0))
        if not (math.isfinite(inten) and inten >= 0):
            raise ValueError(f"{name}['intensity']: expected a non-negative number")
        out.append(Light(tuple(d / np.linalg.norm(d)), inten,
                         _rgb(entry.get("color", (1.0, 1.0, 1.0)), f"{name}['color']")))
    return Lighting(lights=tuple(out), ambient=_rgb(lights.get("ambient", 0.25),
                                                     "lights['ambient']"))


def _output_camera(camera: Camera, width, height) -> Camera:
    if width is None and height is None:
        return camera
    w = camera.width if width is None else int(width)
    factor = w / camera.width
    h = round(camera.height * factor) if height is None else int(height)
    if w < 1 or h < 1:
        raise ValueError(f"width, height: expected positive sizes, got {width}x{height}")
    if abs(camera.height * factor - h) > 0.5:
        raise ValueError(f"width, height: {w}x{h} does not have the aspect ratio of the "
                         f"tracked camera ({camera.width}x{camera.height})")
    return camera if (w, h) == (camera.width, camera.height) else camera.scaled(factor)


def _baked_mesh(part, local):
    """The part's mesh with its scale and pivot offset applied, creases kept sharp."""
    import trimesh

    mesh = part.mesh.copy()
    mesh.apply_transform(local)
    if part.texture is None and getattr(mesh.visual, "kind", None) is None:
        # split vertices at creases so boxes stay boxy (meshes with colours or
        # UVs keep their own vertices: those live on them)
        mesh = trimesh.graph.smooth_shade(mesh, angle=_SMOOTH_ANGLE)
    return mesh


def _has_vertex_colours(mesh) -> bool:
    return getattr(mesh.visual, "kind", None) == "vertex"


def _pyrender_mesh(pyrender, part, mesh):
    if part.color is None and part.texture is None and not _has_vertex_colours(mesh):
        # the mesh's own material (a GLB's, an OBJ's MTL with its texture)
        return pyrender.Mesh.from_trimesh(mesh, smooth=True)
    kw = {}
    uv = None
    colour_0 = None
    if _has_vertex_colours(mesh):
        # vertex colours are linear albedo x 255 (they multiply the base colour)
        colour_0 = np.asarray(mesh.visual.vertex_colors, np.float32)[:, :3] / 255.0
    if part.texture is not None:
        channels = "RGBA" if part.texture.shape[2] == 4 else "RGB"
        kw["baseColorTexture"] = pyrender.Texture(source=part.texture,
                                                  source_channels=channels)
        uv = np.asarray(mesh.visual.uv, np.float32)
    colour = part.color if part.color is not None else (1.0, 1.0, 1.0)
    mat = pyrender.MetallicRoughnessMaterial(baseColorFactor=(*colour, 1.0),
                                             metallicFactor=part.metallic,
                                             roughnessFactor=part.roughness, **kw)
    prim = pyrender.Primitive(positions=np.asarray(mesh.vertices, np.float32),
                              normals=np.asarray(mesh.vertex_normals, np.float32),
                              texcoord_0=uv, color_0=colour_0,
                              indices=np.asarray(mesh.faces, np.uint32),
                              material=mat)
    return pyrender.Mesh(primitives=[prim])


class AvatarRenderer:
    """The avatar of one rig posed along one track, ready to render frames.

    Parameters
    ----------
    rig : Rig
    track : PoseTrack
    width, height : int, optional
        Output size; default the tracked camera's.  One alone keeps the
        aspect ratio; both must match it.
    lights : Lighting or mapping, optional
        ``{"ambient": [r, g, b] or float, "lights": [{"direction": [x, y, z],
        "intensity": float, "color": [r, g, b]}, ...]}`` with world
        directions the light travels; default :func:`default_lighting`.
    antialias : int
        Sub-samples per pixel along each axis (1 to 4; default 2).

    Raises
    ------
    RenderError
        No offscreen OpenGL (EGL) context can be created.
    """

    def __init__(self, rig, track, *, width=None, height=None, lights=None, antialias=2):
        antialias = int(antialias)
        if not 1 <= antialias <= 4:
            raise ValueError(f"antialias: expected 1 to 4 sub-samples per axis, got {antialias}")
        self.rig = rig
        self.track = track
        self.camera = _output_camera(track.setup.camera, width, height)
        self.ss = antialias
        self.hi = self.camera.scaled(antialias) if antialias > 1 else self.camera
        self.lighting = _lighting(lights, self.camera)
        self._pyrender = _gl.import_pyrender("the avatar")
        self._locals = None
        self.scene = None

    def _build_scene(self, transforms):
        pyrender = self._pyrender
        lt = self.lighting
        self.scene = pyrender.Scene(bg_color=(0.0, 0.0, 0.0, 0.0), ambient_light=lt.ambient)
        self._locals = [local for _p, _r, local in transforms]
        self._nodes = [self.scene.add(_pyrender_mesh(pyrender, part, _baked_mesh(part, local)),
                                      pose=rigid)
                       for part, rigid, local in transforms]
        for light in lt.lights:
            z = -np.asarray(light.direction, float)  # a directional light shines along -z
            x = np.cross((0.0, 1.0, 0.0), z)
            if np.linalg.norm(x) < 1e-6:
                x = np.array([1.0, 0.0, 0.0])
            x /= np.linalg.norm(x)
            pose = np.eye(4)
            pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
            self.scene.add(pyrender.DirectionalLight(color=light.color,
                                                     intensity=light.intensity), pose=pose)
        # pyrender puts pixel centres at i + 0.5, OpenCV at i
        cam = pyrender.IntrinsicsCamera(fx=self.hi.focal_px, fy=self.hi.focal_px,
                                        cx=self.hi.principal[0] + 0.5,
                                        cy=self.hi.principal[1] + 0.5,
                                        znear=_ZNEAR, zfar=_ZFAR)
        R = self.camera.R
        pose = np.eye(4)
        pose[:3, :3] = np.stack([R[0], -R[1], -R[2]], axis=1)  # OpenCV -> OpenGL axes
        pose[:3, 3] = self.camera.position
        self.scene.add(cam, pose=pose)

    def _draw(self, transforms):
        pyrender = self._pyrender
        for attempt in (0, 1):
            if self.scene is None or any(not np.allclose(a, b, atol=1e-12) for a, b in
                                         zip(self._locals, (t[2] for t in transforms))):
                self._build_scene(transforms)
            for node, (_part, rigid, _local) in zip(self._nodes, transforms):
                self.scene.set_pose(node, rigid)
            gl = _gl.offscreen(pyrender)
            gl.viewport_width, gl.viewport_height = self.hi.width, self.hi.height
            try:
                with _gl.without_multisampling():
                    return gl.render(self.scene)
            except Exception as exc:
                # most likely another OffscreenRenderer was deleted and took
                # the shared EGL display with it: start over once
                _gl.forget_offscreen(gl)
                self.scene = None
                if attempt:
                    raise RenderError(f"offscreen rendering of the avatar failed: {exc}; "
                                      f"{_gl.EGL_HINT}") from None
        raise AssertionError("unreachable")

    def render(self, frame_index: int):
        """Render one track row.

        Parameters
        ----------
        frame_index : int
            Row of the track (0 .. N−1), not the plate frame number.

        Returns
        -------
        rgba : (H, W, 4) float32 ndarray
            Premultiplied linear RGBA (``rgb <= alpha``); all zero for an
            unfitted row.
        depth : (H, W) float32 ndarray
            Metres along the optical axis to the nearest avatar surface seen
            in the pixel; ``inf`` where alpha is 0.
        """
        W, H = self.camera.width, self.camera.height
        transforms = part_transforms(self.rig, self.track, frame_index)
        if transforms is None:
            return np.zeros((H, W, 4), np.float32), np.full((H, W), np.inf, np.float32)
        colour, depth = self._draw(transforms)
        s = self.ss
        rgba = np.zeros((H, W, 4), np.float32)
        zout = np.full((H, W), np.inf, np.float32)
        seen = depth > 0
        rows = np.flatnonzero(seen.any(axis=1))
        if rows.size == 0:
            return rgba, zout
        cols = np.flatnonzero(seen.any(axis=0))
        # Only the avatar's box (whole output pixels) needs filtering: it is
        # a small part of the frame.
        y0, y1 = rows[0] // s, rows[-1] // s + 1
        x0, x1 = cols[0] // s, cols[-1] // s + 1
        sl = (slice(y0 * s, y1 * s), slice(x0 * s, x1 * s))
        seen = seen[sl]
        # pyrender's shader writes colour ** (1 / 2.2); undo it exactly
        lin = _DECODE[colour[sl][..., :3]]
        lin *= seen[..., None]
        z = np.where(seen, depth[sl], np.inf).astype(np.float32)
        h, w = y1 - y0, x1 - x0

        def blocks(a):
            return a.reshape((h, s, w, s) + a.shape[2:])

        out = rgba[y0:y1, x0:x1]
        out[..., :3] = blocks(lin).mean(axis=(1, 3), dtype=np.float32)
        out[..., 3] = blocks(seen.astype(np.float32)).mean(axis=(1, 3), dtype=np.float32)
        out[..., :3] = np.minimum(out[..., :3], out[..., 3:4])
        zout[y0:y1, x0:x1] = blocks(z).min(axis=(1, 3))
        return rgba, zout


def render_avatar(rig, track, frame_index: int, *, width=None, height=None, lights=None,
                  antialias: int = 2):
    """Render the avatar at one track row through the tracked camera.

    See :class:`AvatarRenderer` for the parameters and
    :meth:`AvatarRenderer.render` for the result ``(rgba, depth)``.
    """
    return AvatarRenderer(rig, track, width=width, height=height, lights=lights,
                          antialias=antialias).render(frame_index)


def render_sequence(rig, track, pattern, *, frames=None, width=None, height=None,
                    lights=None, antialias: int = 2, progress=None) -> list[str]:
    """Render the avatar for a range of plate frames into an image sequence.

    Parameters
    ----------
    rig : Rig
    track : PoseTrack
    pattern : str or os.PathLike
        Output pattern with a frame placeholder (``avatar.####.exr``).
        ``.exr``: one multichannel file per frame with ``avatar.R``,
        ``avatar.G``, ``avatar.B``, ``avatar.A`` (premultiplied, half) and
        ``avatar.Z`` (float, metres, ``inf`` where empty).  ``.png``: 8-bit
        sRGB ``R, G, B, A`` with straight alpha (no depth).
    frames : iterable of int, optional
        Plate frame numbers; default every frame of the track.  Unfitted
        frames give empty (transparent) images.
    width, height, lights, antialias
        As for :class:`AvatarRenderer`.
    progress : callable, optional
        Called with 1 after each frame is written (a progress bar's step).

    Returns
    -------
    list of str
        The files written, in frame order.

    Raises
    ------
    InputError
        Unknown output format, no placeholder in the pattern, frames outside
        the track, unwritable files.
    RenderError
        No offscreen OpenGL context.
    """
    from walkswap.io import frame_path, write_image, write_layers

    pattern = os.fspath(pattern)
    ext = os.path.splitext(pattern)[1].lower()
    if ext not in (".exr", ".png"):
        raise InputError(f"unsupported output format {ext or '(none)'!r}; use .exr or .png",
                         path=pattern)
    rows = {int(f): i for i, f in enumerate(track.frames)}
    wanted = list(track.frames) if frames is None else [int(f) for f in frames]
    missing = [f for f in wanted if f not in rows]
    if missing:
        raise InputError(f"frame(s) {missing[:5]}{' ...' if len(missing) > 5 else ''} are not "
                         f"in the track ({int(track.frames[0])}-{int(track.frames[-1])})",
                         path=pattern)
    paths = [frame_path(pattern, f) for f in wanted]
    renderer = AvatarRenderer(rig, track, width=width, height=height, lights=lights,
                              antialias=antialias)
    for f, path in zip(wanted, paths):
        rgba, depth = renderer.render(rows[f])
        if ext == ".exr":
            write_layers(path, {"avatar.R": rgba[..., 0], "avatar.G": rgba[..., 1],
                                "avatar.B": rgba[..., 2], "avatar.A": rgba[..., 3],
                                "avatar.Z": depth})
        else:
            a = rgba[..., 3:4]
            straight = np.where(a > 0, rgba[..., :3] / np.maximum(a, 1e-12), 0.0)
            write_image(path, np.concatenate([straight, a], axis=2).astype(np.float32),
                        channels=["R", "G", "B", "A"])
        if progress is not None:
            progress(1)
    return paths
