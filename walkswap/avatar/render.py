"""Rendering the posed avatar through the tracked camera (pyrender, offscreen).

Outputs per frame (docs/design.md §9): premultiplied scene-linear RGBA and depth
in metres along the camera's optical axis (``inf`` where the avatar is not).
Colour is float all the way: pyrender's PBR shader lights the linear
materials in linear light and writes its result, unencoded, into a 32-bit
float colour buffer (:func:`walkswap.avatar.gl.render_image` with
``linear=True``); there is no 8-bit step before the EXR (a PNG is encoded
from the float result at the very end).
Edges are antialiased by supersampling: each frame is drawn ``antialias``
times larger without multisampling and box filtered in linear light, so that
alpha is the exact fraction of sub-samples that see the avatar and depth is
finite exactly where alpha > 0.  Only the avatar's box on screen is drawn
(an off-centre projection of a crop), into walkswap's own framebuffer
(:func:`walkswap.avatar.gl.render_image`).

The tracked camera follows OpenCV (x right, y down, z forward); the
conversion to OpenGL's camera axes happens here only.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from walkswap.avatar import gl as _gl
from walkswap.avatar.pose import part_transforms
from walkswap.camera import Camera
from walkswap.errors import InputError, RenderError

__all__ = ["Light", "Lighting", "default_lighting", "AvatarRenderer", "render_avatar",
           "render_sequence"]

_ZNEAR, _ZFAR = 0.05, 1000.0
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


_GREY = (0.6, 0.6, 0.6)  # base colour of a mesh without any material of its own


@dataclass(frozen=True, eq=False)
class _Look:
    """What one piece of a part looks like: its material and per-vertex attributes."""

    base: tuple               # linear RGBA base colour factor
    texture: np.ndarray | None  # sRGB uint8 (h, w, 3|4)
    uv: np.ndarray | None     # (n, 2) for the texture
    colours: np.ndarray | None  # (n, 4) float32 linear vertex colours
    metallic: float
    roughness: float


def _image(img):
    """A trimesh material's texture (a PIL image or an array) as uint8 RGB/RGBA, or None."""
    if img is None:
        return None
    if hasattr(img, "mode"):  # PIL
        img = img.convert("RGBA" if "A" in img.getbands() else "RGB")
    arr = np.asarray(img)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (3, 4):
        return None
    return np.ascontiguousarray(arr)


def _factor(colour) -> tuple:
    """A trimesh material colour (uint8 0-255, as trimesh keeps them, or float 0-1) as RGBA."""
    c = np.asarray(colour)
    c = c / 255.0 if c.dtype.kind in "ui" else c.astype(float)
    c = np.concatenate([c.ravel()[:4], [1.0] * (4 - min(4, c.size))])
    return tuple(float(v) for v in np.clip(c, 0.0, 1.0))


def _look(part, piece) -> _Look:
    """The piece's material, with the rig file's keys overriding the mesh's own."""
    import trimesh

    visual = piece.visual
    kind = getattr(visual, "kind", None)
    base, texture, uv, colours = None, None, None, None
    metallic = roughness = None
    if kind == "vertex":
        # vertex colours are linear albedo x 255 (they multiply the base colour)
        colours = np.asarray(visual.vertex_colors, np.float32) / 255.0
    elif isinstance(visual, trimesh.visual.TextureVisuals):
        mat = visual.material
        if isinstance(mat, trimesh.visual.material.PBRMaterial):
            if mat.baseColorFactor is not None:
                base = _factor(mat.baseColorFactor)
            texture = _image(mat.baseColorTexture)
            # glTF's defaults where a file leaves a factor out
            metallic = 1.0 if mat.metallicFactor is None else float(mat.metallicFactor)
            roughness = 1.0 if mat.roughnessFactor is None else float(mat.roughnessFactor)
        elif isinstance(mat, trimesh.visual.material.SimpleMaterial):
            if mat.diffuse is not None:
                base = _factor(mat.diffuse)
            texture = _image(mat.image)
        uv = visual.uv if texture is not None else None
        if uv is None or len(uv) != len(piece.vertices):
            texture = uv = None
    o = part.overrides if part.pieces else frozenset(("color", "texture", "metallic",
                                                       "roughness"))
    if "color" in o and part.color is not None:
        base = (*part.color, 1.0)
    if "texture" in o and part.texture is not None:
        texture, uv = part.texture, visual.uv
    if "metallic" in o or metallic is None:
        metallic = part.metallic
    if "roughness" in o or roughness is None:
        roughness = part.roughness
    if base is None:
        base = (1.0, 1.0, 1.0, 1.0) if (colours is not None or texture is not None) \
            else (*_GREY, 1.0)
    # The avatar is opaque: alpha must be 1 wherever it is drawn (coverage is
    # measured from it), whatever alpha a file's colours or texture carry.
    base = (*base[:3], 1.0)
    if colours is not None:
        colours[:, 3] = 1.0
    if texture is not None and texture.shape[2] == 4:
        texture = np.ascontiguousarray(texture[..., :3])
    return _Look(base=base, texture=texture,
                 uv=None if uv is None else np.asarray(uv, np.float32),
                 colours=colours, metallic=float(np.clip(metallic, 0, 1)),
                 roughness=float(np.clip(roughness, 0, 1)))


def _baked(piece, local, look):
    """The piece with the part's scale and pivot offset applied, creases kept sharp."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=piece.vertices, faces=piece.faces, process=False)
    mesh.apply_transform(local)
    if look.uv is None and look.colours is None:
        # split vertices at creases so boxes stay boxy (meshes with colours or
        # UVs keep their own vertices: those live on them)
        mesh = trimesh.graph.smooth_shade(mesh, angle=_SMOOTH_ANGLE)
    return mesh


class _Batch:
    """All the pieces of one material, every part's, in one primitive posed on the CPU.

    pyrender spends about a millisecond of Python per primitive and frame
    (uniforms, lights, state), more than llvmpipe takes to draw a small
    part; an avatar has 15 parts of one to a few pieces each but only a few
    materials.  So each material's pieces share one vertex buffer in world
    coordinates: every frame the parts' rigid poses are applied to their
    vertex ranges in numpy and the buffer is re-uploaded (a few hundred KB).
    The parts' scaling is constant over a track and baked in once.
    """

    def __init__(self, pyrender, material, blocks, with_colours):
        # blocks: (part index, baked trimesh, look)
        self.ranges = []
        verts, normals, faces, uvs, colours = [], [], [], [], []
        n = 0
        for k, mesh, look in blocks:
            m = len(mesh.vertices)
            self.ranges.append((k, n, n + m))
            verts.append(np.asarray(mesh.vertices, np.float64))
            normals.append(np.asarray(mesh.vertex_normals, np.float64))
            faces.append(np.asarray(mesh.faces, np.int64) + n)
            if look.texture is not None:
                uvs.append(look.uv)
            if with_colours:
                colours.append(look.colours if look.colours is not None
                               else np.ones((m, 4), np.float32))
            n += m
        self.verts = np.concatenate(verts)
        self.normals = np.concatenate(normals)
        uv = np.concatenate(uvs).astype(np.float32) if uvs else None
        col = np.concatenate(colours).astype(np.float32) if with_colours else None
        # pyrender's interleaved layout: position, normal, uv, colour
        self.vbuf = np.hstack([self.verts, self.normals]
                              + ([uv] if uv is not None else [])
                              + ([col] if col is not None else [])).astype(np.float32)
        self.primitive = pyrender.Primitive(
            positions=self.vbuf[:, 0:3], normals=self.vbuf[:, 3:6], texcoord_0=uv,
            color_0=col, indices=np.concatenate(faces).astype(np.uint32), material=material)

    def pose(self, rigids) -> None:
        """Write the world positions and normals for the parts' rigid poses."""
        vb = self.vbuf
        for k, a, b in self.ranges:
            rot, shift = rigids[k][:3, :3], rigids[k][:3, 3]
            vb[a:b, 0:3] = self.verts[a:b] @ rot.T + shift
            vb[a:b, 3:6] = self.normals[a:b] @ rot.T

    def upload(self) -> None:
        """Copy the buffer to GL (the context must be current)."""
        from OpenGL import GL

        buffers = self.primitive._buffers
        if buffers:  # pyrender's first buffer of a primitive is its vertex buffer
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, buffers[0])
            GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, self.vbuf.nbytes, self.vbuf)
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)


def _avatar_batches(pyrender, transforms):
    """The avatar's pieces grouped by material, and each part's bounding-box corners.

    Returns
    -------
    batches : list of _Batch
    corners : (parts, 8, 3) ndarray
        The corners of each baked part's bounding box (its scaled frame, m):
        where the part can be on screen once posed.
    """
    import hashlib

    groups, corners, textures = {}, [], {}
    for k, (part, _rigid, local) in enumerate(transforms):
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for piece in part.meshes:
            look = _look(part, piece)
            mesh = _baked(piece, local, look)
            lo = np.minimum(lo, mesh.vertices.min(axis=0))
            hi = np.maximum(hi, mesh.vertices.max(axis=0))
            tex = None
            if look.texture is not None:
                tex = (look.texture.shape, hashlib.sha1(look.texture.tobytes()).hexdigest())
                textures.setdefault(tex, look.texture)
            key = (look.base, tex, look.metallic, look.roughness)
            groups.setdefault(key, []).append((k, mesh, look))
        corners.append([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    batches = []
    for (base, tex, metallic, roughness), blocks in groups.items():
        kw = {}
        if tex is not None:
            kw["baseColorTexture"] = pyrender.Texture(source=textures[tex],
                                                      source_channels="RGB")
        material = pyrender.MetallicRoughnessMaterial(baseColorFactor=base,
                                                      metallicFactor=metallic,
                                                      roughnessFactor=roughness, **kw)
        with_colours = any(look.colours is not None for _k, _m, look in blocks)
        batches.append(_Batch(pyrender, material, blocks, with_colours))
    return batches, np.asarray(corners, float)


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
    crop : bool
        Draw only the avatar's box on screen (the projected bounding boxes
        of its posed parts, plus a pixel), through an off-centre projection,
        and paste it into the frame.  The result is the full-frame render's
        (up to the rounding of the projection); default True.

    Raises
    ------
    RenderError
        No offscreen OpenGL (EGL) context can be created.
    """

    def __init__(self, rig, track, *, width=None, height=None, lights=None, antialias=2,
                 crop=True):
        antialias = int(antialias)
        if not 1 <= antialias <= 4:
            raise ValueError(f"antialias: expected 1 to 4 sub-samples per axis, got {antialias}")
        self.rig = rig
        self.track = track
        self.camera = _output_camera(track.setup.camera, width, height)
        self.ss = antialias
        self.hi = self.camera.scaled(antialias) if antialias > 1 else self.camera
        self.crop = bool(crop)
        self.lighting = _lighting(lights, self.camera)
        self._pyrender = _gl.import_pyrender("the avatar")
        self._locals = None
        self.scene = None
        self._R = self.camera.R

    def _build_scene(self, transforms):
        pyrender = self._pyrender
        lt = self.lighting
        self.scene = pyrender.Scene(bg_color=(0.0, 0.0, 0.0, 0.0), ambient_light=lt.ambient)
        # the parts' scaling is baked into the vertex buffers: constant over a
        # track, but checked so that a changed track cannot go unnoticed
        self._locals = np.stack([local for _p, _r, local in transforms])
        self._batches, self._corners = _avatar_batches(pyrender, transforms)
        for i, batch in enumerate(self._batches):
            # named: render_image draws in name order (reproducible)
            self.scene.add_node(_gl.stable_node(
                pyrender, f"avatar{i:03d}", mesh=pyrender.Mesh(primitives=[batch.primitive])))
        for light in lt.lights:
            z = -np.asarray(light.direction, float)  # a directional light shines along -z
            x = np.cross((0.0, 1.0, 0.0), z)
            if np.linalg.norm(x) < 1e-6:
                x = np.array([1.0, 0.0, 0.0])
            x /= np.linalg.norm(x)
            pose = np.eye(4)
            pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
            self.scene.add_node(_gl.stable_node(
                pyrender, f"light{len(self.scene.light_nodes):03d}", matrix=pose,
                light=pyrender.DirectionalLight(color=light.color, intensity=light.intensity)))
        # pyrender puts pixel centres at i + 0.5, OpenCV at i; the principal
        # point moves with the crop (see _draw)
        self._cam = pyrender.IntrinsicsCamera(fx=self.hi.focal_px, fy=self.hi.focal_px,
                                              cx=self.hi.principal[0] + 0.5,
                                              cy=self.hi.principal[1] + 0.5,
                                              znear=_ZNEAR, zfar=_ZFAR)
        R = self._R
        pose = np.eye(4)
        pose[:3, :3] = np.stack([R[0], -R[1], -R[2]], axis=1)  # OpenCV -> OpenGL axes
        pose[:3, 3] = self.camera.position
        self.scene.add(self._cam, pose=pose)

    def _upload(self):
        for batch in self._batches:
            batch.upload()

    def _region(self, transforms):
        """The output pixels the avatar can cover: ``(x0, y0, x1, y1)``, or None if none.

        The posed corners of every part's bounding box, projected: their
        convex hull holds the part's projection.  One pixel of margin covers
        the half-pixel footprint of the edge pixels and rounding.
        """
        W, H = self.camera.width, self.camera.height
        if not self.crop:
            return 0, 0, W, H
        rot = np.stack([t[1][:3, :3] for t in transforms])
        shift = np.stack([t[1][:3, 3] for t in transforms])
        world = np.einsum("pij,pkj->pki", rot, self._corners) + shift[:, None, :]
        cam = (world.reshape(-1, 3) - self.camera.position) @ self._R.T
        if np.any(cam[:, 2] <= _ZNEAR):
            return 0, 0, W, H  # reaches behind the near plane: no simple bound
        uv = cam[:, :2] / cam[:, 2:3] * self.camera.focal_px + self.camera.principal
        (u0, v0), (u1, v1) = uv.min(axis=0), uv.max(axis=0)
        x0, y0 = max(0, math.floor(u0 + 0.5) - 1), max(0, math.floor(v0 + 0.5) - 1)
        x1, y1 = min(W, math.floor(u1 + 0.5) + 2), min(H, math.floor(v1 + 0.5) + 2)
        if x0 >= x1 or y0 >= y1:
            return None
        return x0, y0, x1, y1

    def _draw(self, transforms, region, depth):
        pyrender = self._pyrender
        x0, y0, x1, y1 = region
        s = self.ss
        for attempt in (0, 1):
            if self.scene is None or not np.array_equal(
                    self._locals, np.stack([t[2] for t in transforms])):
                self._build_scene(transforms)
            rigids = [rigid for _part, rigid, _local in transforms]
            for batch in self._batches:
                batch.pose(rigids)
            self._cam.cx = self.hi.principal[0] + 0.5 - x0 * s
            self._cam.cy = self.hi.principal[1] + 0.5 - y0 * s
            gl = _gl.offscreen(pyrender)
            try:
                return _gl.render_image(gl, self.scene, (x1 - x0) * s, (y1 - y0) * s,
                                        depth=depth, prepare=self._upload, linear=True)
            except Exception as exc:
                # most likely another OffscreenRenderer was deleted and took
                # the shared EGL display with it: start over once
                _gl.forget_offscreen(gl)
                self.scene = None
                if attempt:
                    raise RenderError(f"offscreen rendering of the avatar failed: {exc}; "
                                      f"{_gl.EGL_HINT}") from None
        raise AssertionError("unreachable")

    def render(self, frame_index: int, *, depth: bool = True):
        """Render one track row.

        Parameters
        ----------
        frame_index : int
            Row of the track (0 .. N−1), not the plate frame number.
        depth : bool
            Compute the depth image (default); False skips reading the depth
            buffer and returns None for it.

        Returns
        -------
        rgba : (H, W, 4) float32 ndarray
            Premultiplied scene-linear RGBA: alpha is the covered fraction
            of the pixel, RGB the covered sub-samples' radiance summed over
            the pixel (0 where alpha is 0; above 1 where a highlight is
            brighter than diffuse white); all zero for an unfitted row.
        depth : (H, W) float32 ndarray or None
            Metres along the optical axis to the nearest avatar surface seen
            in the pixel; ``inf`` where alpha is 0.
        """
        W, H = self.camera.width, self.camera.height
        rgba = np.zeros((H, W, 4), np.float32)
        zout = np.full((H, W), np.inf, np.float32) if depth else None
        transforms = part_transforms(self.rig, self.track, frame_index)
        if transforms is None:
            return rgba, zout
        if self.scene is None:
            self._build_scene(transforms)
        region = self._region(transforms)
        if region is None:
            return rgba, zout
        colour, window = self._draw(transforms, region, depth)
        x0, y0, x1, y1 = region
        h, w, s = y1 - y0, x1 - x0, self.ss
        # Work in GL's row order (bottom row first: the buffers' own layout,
        # contiguous) and flip the small result once when pasting it.
        colour = colour[::-1]
        # float scene-linear colour; the opaque shader writes alpha 1 where it
        # drew, the clear colour is 0: the box filter of the sub-samples is
        # the premultiplied pixel
        lo = colour if s == 1 else cv2.resize(colour, (w, h), interpolation=cv2.INTER_AREA)
        rgba[y0:y1, x0:x1] = lo[::-1]
        if depth:
            # nearest sub-sample; the window depth grows with the distance,
            # so take the minimum before converting it to metres
            d = window[::-1]
            if s > 1:
                d = cv2.erode(d, np.ones((s, s), np.uint8), anchor=(0, 0),
                              borderType=cv2.BORDER_REPLICATE)[::s, ::s]
            ndc = 2.0 * d - 1.0
            z = (2.0 * _ZNEAR * _ZFAR) / (_ZFAR + _ZNEAR - ndc * (_ZFAR - _ZNEAR))
            zout[y0:y1, x0:x1] = np.where(d < 1.0, z, np.inf)[::-1]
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
                    lights=None, antialias: int = 2, progress=None, attributes=None,
                    display_origin=(0, 0)) -> list[str]:
    """Render the avatar for a range of plate frames into an image sequence.

    Parameters
    ----------
    rig : Rig
    track : PoseTrack
    pattern : str or os.PathLike
        Output pattern with a frame placeholder (``avatar.####.exr``).
        ``.exr``: one multichannel file per frame with the avatar as the
        unprefixed ``R``, ``G``, ``B``, ``A`` (premultiplied, half) and
        ``depth.Z`` (float, metres, ``inf`` where empty), and the standard
        attributes (:func:`walkswap.io.exrmeta.frame_attributes`: fps,
        time code, the track's camera, score and stance).  ``.png``: 8-bit
        sRGB ``R, G, B, A`` with straight alpha (no depth), encoded from
        the float render.
    frames : iterable of int, optional
        Plate frame numbers; default every frame of the track.  Unfitted
        frames give empty (transparent) images.
    width, height, lights, antialias
        As for :class:`AvatarRenderer`.
    progress : callable, optional
        ``progress(done, total)`` in frames, after each frame is written.
    attributes : callable, optional
        ``attributes(frame) -> dict``: EXR header attributes that replace or
        add to the ones made from the track (the input's time code...).
    display_origin : (int, int)
        The display window's corner (a plate's display window need not
        start at 0, 0); the render covers the display window.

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
    from walkswap.io.exrmeta import frame_attributes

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
    for done, (f, path) in enumerate(zip(wanted, paths), 1):
        rgba, depth = renderer.render(rows[f])
        if ext == ".exr":
            h, w = depth.shape
            attrs = frame_attributes(f, fps=track.setup.fps, camera=track.setup.camera,
                                     display=(w, h), walkers=[(track, rows[f])])
            if attributes is not None:
                attrs.update(attributes(f))
            write_layers(path, {"R": rgba[..., 0], "G": rgba[..., 1], "B": rgba[..., 2],
                                "A": rgba[..., 3], "depth.Z": depth},
                         origin=display_origin, display_window=(*display_origin, w, h),
                         attributes=attrs)
        else:
            a = rgba[..., 3:4]
            straight = np.where(a > 0, rgba[..., :3] / np.maximum(a, 1e-12), 0.0)
            write_image(path, np.concatenate([straight, a], axis=2).astype(np.float32),
                        channels=["R", "G", "B", "A"])
        if progress is not None:
            progress(done, len(paths))
    return paths
