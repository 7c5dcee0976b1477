"""Synthetic test shots: a person-like figure walking through a textured room.

:func:`synthetic_walker` renders, through a fixed pinhole camera, a walker
built from its own meshes (tapered limbs, a lofted torso with chest, waist
and hips, shoes, hands, a head with hair and a nose, a shirt and baggier
trousers) walking a straight line across a room with a tiled floor, a back
wall with posters and a door, a bench and a plant, optionally behind a
pillar.  It returns a :class:`SyntheticShot` holding the ground truth: the
nine parameters and 3D joints per frame (from :mod:`walkswap.testing.motion`,
independent of :mod:`walkswap.body`), stance legs and footholds, the clean
plate, the mattes and the occluder mask.

The walker is deliberately *not* the matcher's body model (spheres and
cylinders): a matcher tested against its own model proves nothing.  Its
joints are exactly the body-model joints of docs/body-model.md, so the true
parameters are the ones a perfect matcher would find.

Rendering uses pyrender offscreen (EGL, headless).  Each frame is rendered
``antialias`` x ``antialias`` times larger without multisampling and box
filtered in linear light, so that edges are antialiased *and* the true matte
is exact: a pixel is in the matte where at least one of its sub-samples sees
the walker, which is exactly where the noise-free frame differs from the
plate (no shadows, no reflections; the walker changes nothing else).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from walkswap.avatar import gl as _gl
from walkswap.camera import Camera, CameraSetup, WalkLine, WORLD_UP, save_camera_file
from walkswap.errors import InputError, RenderError
from walkswap.testing import motion as _motion

__all__ = ["SyntheticShot", "synthetic_walker", "default_camera", "default_mocap_path",
           "DEFAULT_CLOTHING"]

#: Linear-RGB albedo of the walker's parts (``clothing=`` overrides any of them).
DEFAULT_CLOTHING = {
    "shirt": (0.50, 0.08, 0.06),
    "trousers": (0.07, 0.12, 0.26),
    "shoes": (0.30, 0.22, 0.16),
    "skin": (0.56, 0.36, 0.26),
    "hair": (0.06, 0.035, 0.02),
}

_SOLE_LIFT_M = 0.003  # keeps the shoe off the floor plane, so depth tells them apart
_DEPTH_TOL_M = 1e-3   # walker in front of the static scene by more than this is visible
_ZNEAR, _ZFAR = 0.1, 200.0
_TEXTURE_SEED = 20240611  # the room looks the same whatever the noise seed


def default_camera(width: int = 1280, height: int = 720) -> Camera:
    """The camera of ``samples/camera.yaml`` for an image of ``width`` x ``height``.

    1100 px focal length at 1280 px width (scaled with the width), principal
    point at the image centre, centre at (0, 1.4, 6) m looking at (0, 0.9, 0).
    """
    s = width / 1280.0
    return Camera(width=width, height=height, focal_px=1100.0 * s,
                  principal=(width / 2.0, height / 2.0),
                  position=(0.0, 1.4, 6.0), look_at=(0.0, 0.9, 0.0))


def default_mocap_path() -> Path:
    """Where the CMU walk take lies in a development checkout (``../shared/realdata``)."""
    return (Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata" / "mocap"
            / "cmu_02_01_walk.bvh")


# --------------------------------------------------------------------------
# meshes

def _loft(rings, n_around=20):
    """Closed surface through elliptic rings.

    Parameters
    ----------
    rings : (K, 5) array_like
        ``(y, ax, az, cx, cz)`` per ring: height along the local y axis,
        semi-axes along x and z, ring centre in x and z (metres).  The first
        and the last ring are the poles (their semi-axes are ignored).

    Returns
    -------
    vertices : (V, 3) ndarray
    faces : (F, 3) ndarray of int
    """
    r = np.asarray(rings, dtype=float)
    th = np.linspace(0.0, 2.0 * np.pi, n_around, endpoint=False)
    verts = [r[0, [3, 0, 4]]]
    for y, ax, az, cx, cz in r[1:-1]:
        verts.extend(np.stack([cx + ax * np.cos(th), np.full_like(th, y),
                               cz + az * np.sin(th)], axis=1))
    verts.append(r[-1, [3, 0, 4]])
    verts = np.array(verts)
    k = len(r) - 2
    faces = []
    ring = lambda i: 1 + i * n_around  # noqa: E731
    for j in range(n_around):
        jn = (j + 1) % n_around
        faces.append([0, ring(0) + jn, ring(0) + j])
        for i in range(k - 1):
            a, b = ring(i) + j, ring(i) + jn
            c, d = ring(i + 1) + j, ring(i + 1) + jn
            faces += [[a, b, d], [a, d, c]]
        last = len(verts) - 1
        faces.append([last, ring(k - 1) + j, ring(k - 1) + jn])
    return verts, np.array(faces)


def _trimesh(verts, faces):
    import trimesh

    mesh = trimesh.Trimesh(verts, faces, process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _loft_mesh(rings, H, n_around=20):
    """A loft with ring parameters given as fractions of the body height H."""
    return _trimesh(*_loft(np.asarray(rings, float) * H, n_around))


def _shoe_mesh(H):
    """Shoe in the body frame at the ankle (x left, y up, z forward), sole on the floor."""
    import trimesh

    sole = -_motion.SEGMENTS["ankle_height"] * H + _SOLE_LIFT_M
    pts = []
    # stations along the foot: (z, half width, top height above the sole)
    for z, w, top in ((-0.036, 0.020, 0.050), (-0.026, 0.025, 0.055), (0.0, 0.027, 0.052),
                      (0.040, 0.029, 0.036), (0.075, 0.031, 0.026), (0.100, 0.027, 0.021),
                      (0.118, 0.017, 0.016), (0.126, 0.006, 0.011)):
        for a in np.linspace(0.0, np.pi, 9):
            # a rounded cross-section: flat sole, round upper
            x = w * np.cos(a)
            pts.append((x * H, sole, z * H))
            pts.append((x * H, sole + (0.35 * top + 0.65 * top * np.sin(a)) * H, z * H))
    hull = trimesh.convex.convex_hull(np.array(pts))
    return _trimesh(hull.vertices, hull.faces)


def _walker_parts(H):
    """The walker's rigid parts: name -> list of (trimesh, material key).

    Local frames: ``body`` and ``shoe_*`` in the body frame (x = walker's
    left, y = up, z = forward) at the pelvis / ankle; limbs in a frame at
    their proximal joint with y pointing from the distal joint back to it,
    x = left and z = x cross y.
    """
    import trimesh

    seg = _motion.SEGMENTS
    sh = seg["shoulder_above_pelvis"]
    head_c = sh + seg["head_above_neck"]
    hips = _loft_mesh([(-0.088, 0, 0, 0, -0.004), (-0.082, 0.055, 0.045, 0, -0.004),
                       (-0.060, 0.090, 0.064, 0, -0.006), (-0.020, 0.101, 0.070, 0, -0.010),
                       (0.030, 0.098, 0.066, 0, -0.006), (0.080, 0.088, 0.058, 0, 0.0),
                       (0.115, 0.086, 0.057, 0, 0.0), (0.118, 0, 0, 0, 0)], H, 28)
    torso = _loft_mesh([(0.070, 0, 0, 0, 0), (0.075, 0.091, 0.062, 0, 0.0),
                        (0.140, 0.089, 0.061, 0, 0.006), (0.205, 0.099, 0.069, 0, 0.013),
                        (0.255, 0.110, 0.064, 0, 0.008), (0.284, 0.104, 0.054, 0, 0.0),
                        (0.300, 0.070, 0.042, 0, -0.002), (0.309, 0.034, 0.030, 0, -0.004),
                        (0.311, 0, 0, 0, -0.004)], H, 28)
    neck = _loft_mesh([(0.27, 0, 0, 0, -0.004), (0.275, 0.034, 0.034, 0, -0.004),
                       (0.33, 0.030, 0.031, 0, 0.0), (0.37, 0.027, 0.028, 0, 0.004),
                       (0.375, 0, 0, 0, 0.004)], H, 16)
    head_rings = np.array([(-0.068, 0, 0, 0, 0.020), (-0.064, 0.024, 0.024, 0, 0.026),
                           (-0.050, 0.040, 0.046, 0, 0.014), (-0.025, 0.049, 0.057, 0, 0.005),
                           (0.005, 0.052, 0.062, 0, 0.0), (0.032, 0.049, 0.059, 0, -0.004),
                           (0.052, 0.037, 0.044, 0, -0.006), (0.062, 0.019, 0.022, 0, -0.006),
                           (0.065, 0, 0, 0, -0.006)])
    head_rings[:, 0] += head_c
    head = _loft_mesh(head_rings, H, 24)
    # the hair shell is shifted back: the face pokes out of it below the
    # hairline, the back and the top of the head stay covered
    hair_rings = np.array([(-0.035, 0, 0, 0, -0.030), (-0.030, 0.046, 0.052, 0, -0.020),
                           (0.000, 0.055, 0.066, 0, -0.012), (0.030, 0.054, 0.066, 0, -0.009),
                           (0.052, 0.042, 0.052, 0, -0.009), (0.0635, 0.021, 0.026, 0, -0.008),
                           (0.0665, 0, 0, 0, -0.008)])
    hair_rings[:, 0] += head_c
    hair = _loft_mesh(hair_rings, H, 24)
    nose = trimesh.creation.cone(radius=0.010 * H, height=0.030 * H, sections=10)
    nose.apply_translation([0.0, (head_c - 0.008) * H, 0.050 * H])
    ears = []
    for side in (1, -1):
        ear = trimesh.creation.icosphere(subdivisions=1, radius=1.0)
        ear.apply_scale([0.008 * H, 0.016 * H, 0.011 * H])
        ear.apply_translation([side * 0.051 * H, head_c * H, -0.004 * H])
        ears.append(ear)

    L_up, L_fore = seg["upper_arm"], seg["forearm"]
    sleeve = _loft_mesh([(0.030, 0, 0, 0, 0), (0.022, 0.024, 0.026, 0, 0),
                         (0.0, 0.034, 0.036, 0, 0), (-0.060, 0.032, 0.033, 0, 0),
                         (-0.100, 0.031, 0.032, 0, 0), (-0.104, 0, 0, 0, 0)], H)
    upper_arm = _loft_mesh([(-0.080, 0, 0, 0, 0), (-0.085, 0.025, 0.026, 0, 0),
                            (-L_up, 0.022, 0.023, 0, 0), (-L_up - 0.012, 0.016, 0.016, 0, 0),
                            (-L_up - 0.018, 0, 0, 0, 0)], H)
    forearm = _loft_mesh([(0.012, 0, 0, 0, 0), (0.006, 0.019, 0.020, 0, 0),
                          (-0.040, 0.022, 0.024, 0, 0.002), (-L_fore + 0.01, 0.016, 0.018, 0, 0),
                          (-L_fore - 0.004, 0.014, 0.016, 0, 0), (-L_fore - 0.008, 0, 0, 0, 0)], H)
    hand = _loft_mesh([(-L_fore + 0.004, 0, 0, 0, 0), (-L_fore - 0.002, 0.012, 0.019, 0, 0.0),
                       (-L_fore - 0.035, 0.013, 0.025, 0, 0.003),
                       (-L_fore - 0.065, 0.012, 0.022, 0, 0.006),
                       (-L_fore - 0.088, 0.009, 0.015, 0, 0.007),
                       (-L_fore - 0.100, 0, 0, 0, 0.007)],
                      H)
    L_th, L_sh = seg["thigh"], seg["shank"]
    thigh = _loft_mesh([(0.045, 0, 0, 0, 0), (0.035, 0.040, 0.044, 0, 0),
                        (0.0, 0.056, 0.062, 0, 0.002), (-0.070, 0.054, 0.059, 0, 0.004),
                        (-0.170, 0.046, 0.050, 0, 0.002), (-L_th, 0.042, 0.045, 0, 0.0),
                        (-L_th - 0.022, 0.033, 0.035, 0, -0.002), (-L_th - 0.035, 0, 0, 0, -0.002)],
                       H, 24)
    shank = _loft_mesh([(0.028, 0, 0, 0, 0), (0.018, 0.036, 0.038, 0, 0),
                        (0.0, 0.042, 0.045, 0, 0), (-0.080, 0.041, 0.044, 0, -0.002),
                        (-0.180, 0.037, 0.040, 0, -0.002), (-L_sh + 0.012, 0.037, 0.042, 0, 0.002),
                        (-L_sh + 0.004, 0.038, 0.043, 0, 0.003), (-L_sh + 0.002, 0, 0, 0, 0.003)],
                       H, 24)
    shoe = _shoe_mesh(H)
    parts = {"body": [(hips, "trousers"), (torso, "shirt"), (neck, "skin"), (head, "skin"),
                      (hair, "hair"), (nose, "skin")] + [(e, "skin") for e in ears]}
    for s in "lr":
        parts[f"upper_arm_{s}"] = [(sleeve, "shirt"), (upper_arm, "skin")]
        parts[f"forearm_{s}"] = [(forearm, "skin"), (hand, "skin")]
        parts[f"thigh_{s}"] = [(thigh, "trousers")]
        parts[f"shank_{s}"] = [(shank, "trousers")]
        parts[f"shoe_{s}"] = [(shoe, "shoes")]
    return parts


def _part_poses(joints, walk, i):
    """4x4 world poses of the walker's parts at frame index ``i``."""
    l = np.asarray(walk.left, float)
    f = np.asarray(walk.forward, float)
    u = WORLD_UP

    def pose(rot_cols, origin):
        m = np.eye(4)
        m[:3, :3] = np.stack(rot_cols, axis=1)
        m[:3, 3] = origin
        return m

    def limb(a, b):
        pa, pb = joints[a][i], joints[b][i]
        y = pa - pb
        y = y / np.linalg.norm(y)
        z = np.cross(l, y)
        return pose((l, y, z), pa)

    poses = {"body": pose((l, u, f), joints["pelvis"][i])}
    for s in "lr":
        poses[f"upper_arm_{s}"] = limb(f"shoulder_{s}", f"elbow_{s}")
        poses[f"forearm_{s}"] = limb(f"elbow_{s}", f"wrist_{s}")
        poses[f"thigh_{s}"] = limb(f"hip_{s}", f"knee_{s}")
        poses[f"shank_{s}"] = limb(f"knee_{s}", f"ankle_{s}")
        poses[f"shoe_{s}"] = pose((l, u, f), joints[f"ankle_{s}"][i])
    return poses


# --------------------------------------------------------------------------
# textures (sRGB-encoded uint8, as pyrender samples them)

def _smooth_noise(rng, shape, cells):
    """Smooth value noise in [-1, 1] of ``shape`` with about ``cells`` blobs across."""
    import cv2

    h, w = shape
    gh, gw = max(2, int(round(cells * h / max(h, w)))) + 1, max(2, int(cells)) + 1
    grid = rng.uniform(-1.0, 1.0, (gh, gw)).astype(np.float32)
    return cv2.resize(grid, (w, h), interpolation=cv2.INTER_CUBIC)


@functools.lru_cache(maxsize=1)
def _srgb_lut():
    from walkswap.io.color import linear_to_srgb_codes

    return linear_to_srgb_codes(np.arange(65536) / 65535.0, 8)


def _to_u8(lin):
    """Linear [0, 1] to sRGB-encoded uint8 (through a 16-bit lookup table)."""
    idx = (np.clip(lin, 0.0, 1.0) * 65535.0 + 0.5).astype(np.uint16)
    return np.ascontiguousarray(_srgb_lut()[idx])


@functools.lru_cache(maxsize=2)
def _floor_texture(size=2048, tiles=8):
    """Square texture of ``tiles`` x ``tiles`` ceramic tiles with grout and wear."""
    rng = np.random.default_rng(_TEXTURE_SEED)
    px = size // tiles
    palette = np.array([(0.42, 0.36, 0.28), (0.36, 0.31, 0.25), (0.46, 0.41, 0.33),
                        (0.30, 0.27, 0.23), (0.40, 0.37, 0.33)])
    tile_col = palette[rng.integers(len(palette), size=(tiles, tiles))]
    tile_col = tile_col * rng.uniform(0.85, 1.15, (tiles, tiles, 1))
    img = np.repeat(np.repeat(tile_col.astype(np.float32), px, 0), px, 1)
    img = img * (1.0 + 0.18 * _smooth_noise(rng, (size, size), 24)[..., None])
    img = img * (1.0 + 0.10 * _smooth_noise(rng, (size, size), 96)[..., None])
    img = img * (1.0 + 0.06 * rng.standard_normal((size, size, 1), dtype=np.float32))
    yy, xx = np.mgrid[0:size, 0:size]
    grout = ((yy % px) < 4) | ((xx % px) < 4)
    img[grout] = (0.12, 0.11, 0.10)
    return _to_u8(img * 0.9)


@functools.lru_cache(maxsize=2)
def _wall_texture(width=4096, height=1152, metres=(16.0, 4.5)):
    """Back wall: plaster, skirting, a dado rail, a door and posters."""
    rng = np.random.default_rng(_TEXTURE_SEED + 1)
    ppm = width / metres[0]
    img = np.empty((height, width, 3), np.float32)
    img[:] = (0.62, 0.58, 0.50)
    img *= 1.0 + 0.10 * _smooth_noise(rng, (height, width), 40)[..., None]
    img *= 1.0 + 0.04 * rng.standard_normal((height, width, 1))

    def rows(y0, y1):  # metres above the floor to texture rows (row 0 at the top)
        return slice(int(height - y1 * ppm), int(height - y0 * ppm))

    def cols(x0, x1):  # metres from the texture's left edge
        return slice(int(x0 * ppm), int(x1 * ppm))

    img[rows(1.0, 1.05), :] = (0.30, 0.22, 0.15)
    img[rows(0.0, 1.0), :] *= (0.80, 0.86, 0.95)
    img[rows(0.0, 0.12), :] = (0.18, 0.15, 0.12)
    # a door left of centre
    img[rows(0.0, 2.15), cols(4.3, 5.3)] = (0.30, 0.18, 0.10)
    img[rows(0.05, 2.10), cols(4.36, 5.24)] = (0.40, 0.25, 0.14)
    img[rows(1.0, 1.05), cols(5.10, 5.20)] = (0.75, 0.70, 0.55)
    # posters: (x0, y0, w, h, kind)
    yy, xx = np.mgrid[0:height, 0:width] / ppm
    posters = [(2.0, 1.3, 0.8, 1.1, "stripes"), (6.3, 1.2, 1.1, 0.8, "circles"),
               (7.9, 1.25, 0.7, 1.0, "blocks"), (9.6, 1.35, 0.9, 0.9, "sun"),
               (11.6, 1.2, 0.8, 1.1, "checker"), (13.3, 1.3, 1.2, 0.8, "stripes")]
    for x0, y0, w, h, kind in posters:
        r, c = rows(y0, y0 + h), cols(x0, x0 + w)
        X = xx[r, c] - x0
        Y = (height / ppm - yy[r, c]) - y0
        base = rng.uniform(0.1, 0.8, 3)
        other = rng.uniform(0.05, 0.7, 3)
        if kind == "stripes":
            m = (np.floor((X + Y) / 0.09) % 2)[..., None]
        elif kind == "circles":
            m = (np.floor(np.hypot(X - w / 2, Y - h / 2) / 0.07) % 2)[..., None]
        elif kind == "checker":
            m = ((np.floor(X / 0.1) + np.floor(Y / 0.1)) % 2)[..., None]
        elif kind == "sun":
            m = (np.hypot(X - w / 2, Y - h * 0.6) < 0.22)[..., None] * 1.0
        else:
            m = ((np.floor(Y / 0.08) % 3 == 0) & (X > 0.1) & (X < w - 0.1)
                 & (np.floor(X / 0.05) % 5 != 0))[..., None] * 1.0
        panel = base * (1 - m) + other * m
        img[r, c] = (0.92, 0.90, 0.86)  # white border
        b = int(0.04 * ppm)
        img[r, c][b:-b, b:-b] = panel[b:-b, b:-b]
    return _to_u8(img)


# --------------------------------------------------------------------------
# pyrender scene

def _import_pyrender():
    return _gl.import_pyrender("the synthetic shot")


# pyrender's 4x MSAA would blur edges the matte cannot see (walkswap.avatar.gl)
_without_multisampling = _gl.without_multisampling


def _material(pyrender, rgb, roughness=0.85, texture=None):
    kw = {}
    if texture is not None:
        kw["baseColorTexture"] = pyrender.Texture(source=texture, source_channels="RGB")
    return pyrender.MetallicRoughnessMaterial(
        baseColorFactor=(*[float(c) for c in rgb], 1.0), metallicFactor=0.0,
        roughnessFactor=roughness, **kw)


def _primitive(pyrender, mesh, material):
    return pyrender.Primitive(positions=np.asarray(mesh.vertices, np.float32),
                              normals=np.asarray(mesh.vertex_normals, np.float32),
                              indices=np.asarray(mesh.faces, np.uint32), material=material)


def _quad(pyrender, corners, uv, material):
    """A textured quad from 4 corners (counter-clockwise seen from its front)."""
    c = np.asarray(corners, np.float32)
    n = np.cross(c[1] - c[0], c[3] - c[0])
    n = np.tile(n / np.linalg.norm(n), (4, 1)).astype(np.float32)
    prim = pyrender.Primitive(positions=c, normals=n, texcoord_0=np.asarray(uv, np.float32),
                              indices=np.array([[0, 1, 2], [0, 2, 3]], np.uint32),
                              material=material)
    return pyrender.Mesh(primitives=[prim])


def _box(pyrender, centre, size, rgb, roughness=0.8):
    import trimesh

    box = trimesh.creation.box(extents=size)
    box.apply_translation(centre)
    return pyrender.Mesh(primitives=[_primitive(pyrender, box, _material(pyrender, rgb,
                                                                          roughness))])


@dataclass
class _Stage:
    """Horizontal frame of the room: origin on the floor, z toward the camera."""

    origin: np.ndarray
    x: np.ndarray
    z: np.ndarray

    def point(self, x, y, z):
        return self.origin + x * self.x + y * WORLD_UP + z * self.z

    def rotation(self):
        return np.stack([self.x, WORLD_UP, self.z], axis=1)


def _stage_for(camera: Camera) -> _Stage:
    origin = np.array([camera.look_at[0], 0.0, camera.look_at[2]])
    back = camera.position - origin
    back[1] = 0.0
    if np.linalg.norm(back) < 1e-6:
        back = -(camera.look_at - camera.position)
        back[1] = 0.0
    z = back / np.linalg.norm(back)
    return _Stage(origin=origin, x=np.cross(WORLD_UP, z), z=z)


def _static_meshes(pyrender, stage, occluder):
    """(name, mesh, pose) of the room; the occluder is named ``"occluder"``."""
    rot = np.eye(4)
    rot[:3, :3] = stage.rotation()
    rot[:3, 3] = stage.origin
    out = []
    z_wall = -2.5
    floor_mat = _material(pyrender, (1, 1, 1), 0.6, _floor_texture())
    x0, x1, z0, z1 = -12.0, 12.0, z_wall, 12.0
    period = 4.0
    out.append(("floor", _quad(pyrender, [(x0, 0, z1), (x1, 0, z1), (x1, 0, z0), (x0, 0, z0)],
                               [(x0 / period, z1 / period), (x1 / period, z1 / period),
                                (x1 / period, z0 / period), (x0 / period, z0 / period)],
                               floor_mat), rot))
    wall_mat = _material(pyrender, (1, 1, 1), 0.9, _wall_texture())
    w_m, h_m = 16.0, 4.5
    u0, u1 = (x0 + w_m / 2) / w_m, (x1 + w_m / 2) / w_m
    out.append(("wall", _quad(pyrender, [(x0, 0, z_wall), (x1, 0, z_wall), (x1, h_m, z_wall),
                                         (x0, h_m, z_wall)],
                              [(u0, 0), (u1, 0), (u1, 1), (u0, 1)], wall_mat), rot))
    wood = (0.30, 0.17, 0.08)
    bx, bz = -2.4, -2.12
    parts = [((bx, 0.44, bz), (1.5, 0.05, 0.40), wood),
             ((bx, 0.70, bz - 0.18), (1.5, 0.30, 0.04), wood)]
    for dx in (-0.65, 0.65):
        parts.append(((bx + dx, 0.21, bz), (0.06, 0.42, 0.36), (0.08, 0.08, 0.08)))
        parts.append(((bx + dx, 0.60, bz - 0.18), (0.05, 0.28, 0.035), (0.08, 0.08, 0.08)))
    for centre, size, rgb in parts:
        out.append(("bench", _box(pyrender, centre, size, rgb), rot))
    import trimesh

    pot = trimesh.creation.cylinder(radius=0.20, height=0.45, sections=24)
    pot.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    pot.apply_translation((3.4, 0.225, -2.1))
    leaves = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    leaves.apply_scale((0.38, 0.48, 0.32))
    leaves.apply_translation((3.4, 0.85, -2.1))
    plant = pyrender.Mesh(primitives=[
        _primitive(pyrender, pot, _material(pyrender, (0.45, 0.20, 0.10))),
        _primitive(pyrender, leaves, _material(pyrender, (0.06, 0.20, 0.05), 0.7))])
    out.append(("plant", plant, rot))
    if occluder is not None:
        centre = occluder["center"]
        w, d, h = occluder["width_m"], occluder["depth_m"], occluder["height_m"]
        if occluder["shape"] == "box":
            mesh = trimesh.creation.box(extents=(w, h, d))
        else:
            mesh = trimesh.creation.cylinder(radius=w / 2, height=h, sections=32)
            mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
        pose = np.eye(4)
        pose[:3, :3] = stage.rotation()
        pose[:3, 3] = np.array([centre[0], h / 2, centre[1]])
        out.append(("occluder", pyrender.Mesh(primitives=[_primitive(
            pyrender, mesh, _material(pyrender, (0.40, 0.39, 0.37), 0.9))]), pose))
    return out


def _lights(pyrender, stage):
    """Soft room light: ambient plus a key, a fill and a rim light, no shadows."""

    def towards(direction, intensity, colour=(1.0, 1.0, 1.0)):
        # a directional light shines along the -z axis of its pose
        d = stage.rotation() @ np.asarray(direction, float)
        z = -d / np.linalg.norm(d)
        x = np.cross(WORLD_UP, z)
        if np.linalg.norm(x) < 1e-6:
            x = stage.x
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        return pyrender.DirectionalLight(color=colour, intensity=intensity), pose

    return [towards((0.45, -1.0, -0.55), 2.6, (1.0, 0.97, 0.92)),
            towards((-0.7, -0.5, -0.4), 1.1, (0.90, 0.95, 1.0)),
            towards((0.1, -0.6, 1.0), 0.9)]


# One offscreen GL context for the whole process (walkswap.avatar.gl): deleting
# any OffscreenRenderer terminates the shared EGL display, so it is never
# deleted; when someone else's deletion has killed it we drop it and rebuild
# (see _Renderer._render_window).


def _offscreen(pyrender):
    return _gl.offscreen(pyrender)


def _forget_offscreen(gl):
    _gl.forget_offscreen(gl)


class _Renderer:
    """The room, the walker and their supersampled passes for one shot.

    The room is rendered once, at ``antialias`` times the image size: the
    plate and its depth.  A frame then renders only the walker, in a window
    around its projected bounding box, and composites it over the plate
    wherever it is nearer than the room.  With no multisampling, no shadows
    and no reflections this is the full render (the tests compare it with
    :meth:`render_reference`: identical but for depth ties in about 0.1 % of
    the walker's pixels, where its own parts intersect), at a fraction of
    the cost.
    """

    def __init__(self, camera: Camera, stage: _Stage, walker_parts, colours, occluder,
                 antialias: int, all_poses):
        self.camera = camera
        self.ss = int(antialias)
        self.hi = camera.scaled(self.ss) if self.ss > 1 else camera
        self._spec = (stage, walker_parts, colours, occluder)
        self.vertices = {name: np.concatenate([np.asarray(m.vertices) for m, _ in items])
                         for name, items in walker_parts.items()}
        self._walker_visible = False
        self._static_keep = lambda n: True
        self._static_attached = True
        self._poses = {}
        self.closed = False
        self._build_scene()
        self.plate_hi, self.static_depth = self._render_window(0, 0, self.hi.width,
                                                               self.hi.height)
        self.plate = self._downsample(self.plate_hi)
        self.occluder_coverage = None
        if "occluder" in self.static:
            self._set_static_visible(lambda n: n == "occluder")
            depth = self._render_window(0, 0, self.hi.width, self.hi.height, depth_only=True)
            seen = (depth > 0) & (np.abs(depth - self.static_depth) <= _DEPTH_TOL_M)
            self.occluder_coverage = self._downsample(seen.astype(np.float32))
        # from here on the walker is drawn alone and composited over the plate
        self._attach_static(False)
        self._set_walker_visible(True)
        boxes = [b for b in (self._bbox(p) for p in all_poses) if b is not None]
        w = max([b[2] - b[0] for b in boxes], default=1)
        h = max([b[3] - b[1] for b in boxes], default=1)
        self.window = (min(int(w), camera.width), min(int(h), camera.height))

    def _build_scene(self):
        """A fresh pyrender scene (new GL objects) in the current visibility and pose state."""
        pyrender = _import_pyrender()
        stage, walker_parts, colours, occluder = self._spec
        self.scene = pyrender.Scene(bg_color=(0.0, 0.0, 0.0, 1.0),
                                    ambient_light=(0.22, 0.22, 0.22))
        self.static = {}
        self.static_nodes = []
        for name, mesh, pose in _static_meshes(pyrender, stage, occluder):
            self.static_nodes.append(pyrender.Node(mesh=mesh, matrix=pose))
            self.static.setdefault(name, []).append(mesh)
        self._attached = False
        self._attach_static(self._static_attached)
        mats = {k: _material(pyrender, v, 0.6 if k == "skin" else 0.85)
                for k, v in colours.items()}
        self.parts = {}
        for name, items in walker_parts.items():
            mesh = pyrender.Mesh(primitives=[_primitive(pyrender, m, mats[k]) for m, k in items])
            self.parts[name] = (mesh, self.scene.add(mesh, pose=np.eye(4)))
        for light, pose in _lights(pyrender, stage):
            self.scene.add(light, pose=pose)
        self.cam = pyrender.IntrinsicsCamera(fx=self.hi.focal_px, fy=self.hi.focal_px,
                                             cx=0.0, cy=0.0, znear=_ZNEAR, zfar=_ZFAR)
        R = self.camera.R
        pose = np.eye(4)
        pose[:3, :3] = np.stack([R[0], -R[1], -R[2]], axis=1)  # OpenCV -> OpenGL axes
        pose[:3, 3] = self.camera.position
        self.scene.add(self.cam, pose=pose)
        self._set_walker_visible(self._walker_visible)
        self._set_static_visible(self._static_keep)
        self._pose(self._poses)

    def _set_walker_visible(self, flag):
        self._walker_visible = bool(flag)
        for mesh, _ in self.parts.values():
            mesh.is_visible = self._walker_visible

    def _attach_static(self, flag):
        """Put the room's meshes in the scene or take them out.

        Out of the scene, pyrender does not keep them on the GPU, so switching
        the shared context between shots re-uploads only the small walker.
        """
        self._static_attached = bool(flag)
        if self._static_attached and not self._attached:
            for node in self.static_nodes:
                self.scene.add_node(node)
        elif not self._static_attached and self._attached:
            for node in self.static_nodes:
                self.scene.remove_node(node)
        self._attached = self._static_attached

    def _set_static_visible(self, keep):
        self._static_keep = keep
        for name, meshes in self.static.items():
            for mesh in meshes:
                mesh.is_visible = bool(keep(name))

    def _bbox(self, poses):
        """Walker's pixel box (x0, y0, x1, y1) in the image, with a margin; None if unseen."""
        pts = np.concatenate([self.vertices[n] @ P[:3, :3].T + P[:3, 3]
                              for n, P in poses.items()])
        uv = self.camera.project(pts)
        if not np.all(np.isfinite(uv)):
            return (0, 0, self.camera.width, self.camera.height)
        x0, y0 = np.floor(uv.min(axis=0)).astype(int) - 2
        x1, y1 = np.ceil(uv.max(axis=0)).astype(int) + 3
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, self.camera.width), min(y1, self.camera.height)
        if x1 <= x0 or y1 <= y0:
            return None
        return (x0, y0, x1, y1)

    def _render_window(self, x0, y0, w, h, depth_only=False):
        """Render the hi-res pixels [x0, x0 + w) x [y0, y0 + h): linear colour and depth."""
        import pyrender

        if self.closed:
            raise RenderError("the shot's renderer was closed")
        for attempt in (0, 1):
            gl = _offscreen(pyrender)
            gl.viewport_width, gl.viewport_height = int(w), int(h)
            # pyrender puts pixel centres at i + 0.5; OpenCV at i
            self.cam.cx = self.hi.principal[0] + 0.5 - x0
            self.cam.cy = self.hi.principal[1] + 0.5 - y0
            try:
                with _without_multisampling():
                    if depth_only:
                        return gl.render(self.scene, flags=pyrender.RenderFlags.DEPTH_ONLY)
                    colour, depth = gl.render(self.scene)
                break
            except Exception as exc:
                # most likely another OffscreenRenderer was deleted and took
                # the shared EGL display with it: start over once
                _forget_offscreen(gl)
                if attempt:
                    raise RenderError(f"offscreen rendering failed: {exc}") from None
                self._build_scene()
        # pyrender's shader writes colour ** (1 / 2.2); undo it exactly
        lin = np.power(colour.astype(np.float32) * np.float32(1 / 255.0), np.float32(2.2))
        return lin, depth

    def _downsample(self, img):
        s = self.ss
        img = np.asarray(img, dtype=np.float32)
        if s == 1:
            return np.ascontiguousarray(img)
        h, w = img.shape[0] // s, img.shape[1] // s
        return img.reshape((h, s, w, s) + img.shape[2:]).mean(axis=(1, 3), dtype=np.float32)

    def _visible(self, depth, static_depth):
        return (depth > 0) & ((static_depth == 0) | (depth < static_depth - _DEPTH_TOL_M))

    def _pose(self, poses):
        self._poses = poses
        for name, pose in poses.items():
            self.scene.set_pose(self.parts[name][1], pose)

    def render(self, poses):
        """Noise-free frame (H, W, 3) float32 linear and walker coverage (H, W) in [0, 1]."""
        W, H = self.camera.width, self.camera.height
        colour = self.plate.copy()
        coverage = np.zeros((H, W), np.float32)
        box = self._bbox(poses)
        if box is None:
            return colour, coverage
        cw, ch = self.window
        x0 = int(np.clip((box[0] + box[2] - cw) // 2, 0, W - cw))
        y0 = int(np.clip((box[1] + box[3] - ch) // 2, 0, H - ch))
        s = self.ss
        self._pose(poses)
        lin, depth = self._render_window(x0 * s, y0 * s, cw * s, ch * s)
        rows, cols = slice(y0 * s, (y0 + ch) * s), slice(x0 * s, (x0 + cw) * s)
        seen = self._visible(depth, self.static_depth[rows, cols])
        comp = np.where(seen[..., None], lin, self.plate_hi[rows, cols])
        colour[y0:y0 + ch, x0:x0 + cw] = self._downsample(comp)
        coverage[y0:y0 + ch, x0:x0 + cw] = self._downsample(seen)
        return colour, coverage

    def render_reference(self, poses):
        """The same as :meth:`render` by one full render of room and walker (slow; for tests)."""
        self._pose(poses)
        self._set_static_visible(lambda n: True)
        self._attach_static(True)
        try:
            lin, depth = self._render_window(0, 0, self.hi.width, self.hi.height)
        finally:
            self._attach_static(False)
        seen = self._visible(depth, self.static_depth)
        return self._downsample(lin), self._downsample(seen)

    def close(self):
        # the GL context is shared (see _GL); dropping the scene frees this
        # shot's GPU buffers the next time another scene is drawn
        self.closed = True
        self.scene = None
        self.parts = {}
        self.static = {}


# --------------------------------------------------------------------------
# the shot

@dataclass(frozen=True, eq=False)
class SyntheticShot:
    """A rendered test shot with its ground truth.

    Attributes
    ----------
    setup : walkswap.camera.CameraSetup
        Camera, walking line, body height and fps (``estimated=False``).
    frame_numbers : tuple of int
        Plate frame numbers, e.g. 1001..1100.
    params : (N, 9) ndarray
        True parameters per frame (:data:`walkswap.testing.motion.PARAM_NAMES`
        order; metres, degrees).
    joints3d : dict of str to (N, 3) ndarray
        True joints, world metres: the body-model joints of
        docs/body-model.md plus ``toe_l`` and ``toe_r``.
    stance : tuple of str
        ``"left"`` / ``"right"`` per frame (the lower ankle).
    footholds : list of dict
        Stance intervals: ``foot``, ``frame_on``, ``frame_off`` (inclusive),
        ``position`` ([x, 0, z] world metres under the planted ankle).
    occluder_mask : (H, W) bool ndarray or None
        Pixels of the plate where the occluder covers at least half the pixel.
    noise, flicker : float
        Sensor-noise standard deviation (linear units) and relative global
        flicker per frame.
    seed : int
        Seeds the noise and flicker (and nothing else).
    clothing : dict
        Linear-RGB albedo per part (``shirt``, ``trousers``, ``shoes``,
        ``skin``, ``hair``).
    motion : str
        ``"curves"`` or ``"mocap"``.
    """

    setup: CameraSetup
    frame_numbers: tuple
    params: np.ndarray
    joints3d: dict
    stance: tuple
    footholds: list
    occluder_mask: np.ndarray | None
    noise: float = 0.004
    flicker: float = 0.0
    seed: int = 0
    clothing: dict = field(default_factory=lambda: dict(DEFAULT_CLOTHING))
    motion: str = "curves"
    _renderer: _Renderer | None = field(default=None, repr=False)
    _poses: tuple = field(default=(), repr=False)
    _plate: np.ndarray | None = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    # -- geometry ---------------------------------------------------------
    @property
    def camera(self) -> Camera:
        return self.setup.camera

    @property
    def joints2d(self) -> dict:
        """Projected true joints: name -> (N, 2) pixels (OpenCV convention)."""
        return {k: self.camera.project(v) for k, v in self.joints3d.items()}

    def index(self, frame: int) -> int:
        """List index of a plate frame number."""
        lookup = self._cache.get("index")
        if lookup is None:
            lookup = self._cache["index"] = {f: i for i, f in enumerate(self.frame_numbers)}
        try:
            return lookup[int(frame)]
        except KeyError:
            raise InputError(f"frame {frame} is not in the shot "
                             f"({self.frame_numbers[0]}-{self.frame_numbers[-1]})",
                             frame=int(frame)) from None

    # -- rendering --------------------------------------------------------
    def _clean(self, frame):
        i = self.index(frame)
        last = self._cache.get("last")
        if last is not None and last[0] == i:
            return last[1], last[2]
        if self._renderer is None or self._renderer.closed:
            raise RenderError("the shot's renderer was closed", frame=int(frame))
        colour, coverage = self._renderer.render(self._poses[i])
        self._cache["last"] = (i, colour, coverage)
        return colour, coverage

    def render_frame(self, frame: int) -> np.ndarray:
        """The plate frame ``frame``: (H, W, 3) float32 scene-linear, with noise.

        Noise (and flicker) are drawn from a generator seeded with
        ``(seed, frame)``, so a frame is the same however often and in
        whatever order it is rendered.
        """
        colour, _ = self._clean(frame)
        if self.noise == 0 and self.flicker == 0:
            return colour.copy()
        rng = np.random.default_rng([self.seed, int(frame)])
        gain = np.float32(1.0 + self.flicker * rng.standard_normal()) if self.flicker else 1.0
        out = colour * gain
        if self.noise:
            out = out + np.float32(self.noise) * rng.standard_normal(colour.shape,
                                                                     dtype=np.float32)
        return np.maximum(out, 0.0, dtype=np.float32)

    def frames(self) -> Iterator[tuple[int, np.ndarray]]:
        """``(frame number, frame)`` for every frame, in order."""
        for f in self.frame_numbers:
            yield f, self.render_frame(f)

    def true_alpha(self, frame: int) -> np.ndarray:
        """Fraction of each pixel where the walker is visible: (H, W) float32 in [0, 1]."""
        return self._clean(frame)[1].copy()

    def true_matte(self, frame: int) -> np.ndarray:
        """Pixels where the walker is visible (in front of everything static): (H, W) bool."""
        return self._clean(frame)[1] > 0

    @property
    def plate(self) -> np.ndarray:
        """The true clean plate: the room without the walker and without noise, (H, W, 3)."""
        return self._plate.copy()

    def close(self) -> None:
        """Release the offscreen renderer (the ground truth stays usable)."""
        if self._renderer is not None:
            self._renderer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- files ------------------------------------------------------------
    def truth_dict(self) -> dict:
        """The ground truth as a JSON-ready mapping (what ``truth/motion.json`` holds)."""
        return {
            "schema": "walkswap.synthetic_truth", "version": 1,
            "units": {"length": "m", "angle": "deg"},
            "coordinates": "world, right-handed, y up, ground plane y = 0",
            "height_m": float(self.setup.height_m), "fps": float(self.setup.fps),
            "motion": self.motion,
            "camera": self.camera.to_dict(), "walk": self.setup.walk.to_dict(),
            "frame_numbers": [int(f) for f in self.frame_numbers],
            "param_names": list(_motion.PARAM_NAMES),
            "params": np.round(self.params, 6).tolist(),
            "joints3d": {k: np.round(v, 6).tolist() for k, v in self.joints3d.items()},
            "stance": list(self.stance),
            "footholds": self.footholds,
            "occluder": self.occluder_mask is not None,
        }

    def write(self, directory, *, fmt: str = "png") -> dict:
        """Write the shot and its ground truth under ``directory``.

        Layout: ``frames/shot.####.<fmt>`` (the noisy plate),
        ``truth/background.<fmt>`` (clean plate), ``truth/matte.####.png``
        (0/255 mattes), ``truth/occluder.png`` (if any), ``truth/motion.json``
        (:meth:`truth_dict`), ``camera.yaml`` (the camera-file format of
        ``samples/camera.yaml``).  Every file is written atomically.

        Parameters
        ----------
        directory : str or os.PathLike
            Created if missing.
        fmt : {"png", "exr"}
            Image format of frames and background: 8-bit sRGB PNG or half
            linear EXR.

        Returns
        -------
        dict
            Paths (str): ``frames`` and ``mattes`` (``####`` patterns),
            ``background``, ``occluder`` (or None), ``motion``, ``camera``.
        """
        from walkswap.io.atomic import atomic_write_text
        from walkswap.io.images import write_image

        if fmt not in ("png", "exr"):
            raise ValueError(f"fmt: expected 'png' or 'exr', got {fmt!r}")
        root = Path(directory)
        try:
            (root / "frames").mkdir(parents=True, exist_ok=True)
            (root / "truth").mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the shot folder: {exc.strerror}",
                             path=root) from None
        pad = max(4, len(str(max(self.frame_numbers))))
        hashes = "#" * pad
        out = {"frames": str(root / "frames" / f"shot.{hashes}.{fmt}"),
               "mattes": str(root / "truth" / f"matte.{hashes}.png"),
               "background": str(root / "truth" / f"background.{fmt}"),
               "occluder": None,
               "motion": str(root / "truth" / "motion.json"),
               "camera": str(root / "camera.yaml")}
        write_image(out["background"], self.plate)
        if self.occluder_mask is not None:
            out["occluder"] = str(root / "truth" / "occluder.png")
            write_image(out["occluder"], self.occluder_mask)
        for f, img in self.frames():
            num = f"{f:0{pad}d}"
            write_image(out["frames"].replace(hashes, num), img)
            write_image(out["mattes"].replace(hashes, num), self.true_matte(f))
        # one key per line, arrays compact: readable and a tenth of indent=1's size
        truth = self.truth_dict()
        text = ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in truth.items())
        atomic_write_text(out["motion"], "{\n" + text + "\n}\n")
        save_camera_file(self.setup, out["camera"])
        return out


# --------------------------------------------------------------------------
# the generator

_CLOTHING_KEYS = frozenset(DEFAULT_CLOTHING)


def _check_clothing(clothing):
    colours = dict(DEFAULT_CLOTHING)
    if clothing is None:
        return colours
    if not isinstance(clothing, Mapping):
        raise ValueError(f"clothing: expected a mapping of part to RGB, got {clothing!r}")
    unknown = set(clothing) - _CLOTHING_KEYS
    if unknown:
        raise ValueError(f"clothing: unknown part(s) {sorted(unknown)}; "
                         f"expected some of {sorted(_CLOTHING_KEYS)}")
    for k, v in clothing.items():
        rgb = np.asarray(v, dtype=float)
        if rgb.shape != (3,) or not np.all((rgb >= 0) & (rgb <= 1)):
            raise ValueError(f"clothing[{k!r}]: expected 3 linear values in [0, 1], got {v!r}")
        colours[k] = tuple(float(c) for c in rgb)
    return colours


def _occluder_spec(occluder, stage, camera, walk, q_mid):
    """The occluder in stage coordinates, or None."""
    if occluder is None or occluder is False:
        return None
    spec = {"shape": "box", "width_m": 0.28, "depth_m": 0.28, "height_m": 3.5}
    if occluder is True:
        # on the line of sight to the middle of the walk, 70 % of the way from
        # the camera: the walker passes behind it half-way through the shot
        target = walk.point_at(q_mid) - stage.origin
        cam = camera.position - stage.origin
        p = cam + 0.7 * (target - cam)
        spec["center"] = (float(p @ stage.x), float(p @ stage.z))
        return spec
    if not isinstance(occluder, Mapping):
        raise ValueError(f"occluder: expected a bool or a mapping, got {occluder!r}")
    unknown = set(occluder) - {"center", "shape", "width_m", "depth_m", "height_m"}
    if unknown or "center" not in occluder:
        raise ValueError("occluder: expected 'center' ([x, z] world ground point) and "
                         "optionally 'shape' ('box' or 'cylinder'), 'width_m', 'depth_m', "
                         f"'height_m'; got {sorted(occluder)}")
    spec.update({k: v for k, v in occluder.items() if k != "center"})
    if spec["shape"] not in ("box", "cylinder"):
        raise ValueError(f"occluder['shape']: expected 'box' or 'cylinder', got {spec['shape']!r}")
    for k in ("width_m", "depth_m", "height_m"):
        spec[k] = float(spec[k])
        if not spec[k] > 0:
            raise ValueError(f"occluder[{k!r}]: expected a positive size, got {spec[k]!r}")
    c = np.asarray(occluder["center"], dtype=float)
    if c.shape == (3,):
        c = c[[0, 2]]
    if c.shape != (2,):
        raise ValueError(f"occluder['center']: expected [x, z], got {occluder['center']!r}")
    p = np.array([c[0], 0.0, c[1]]) - stage.origin
    spec["center"] = (float(p @ stage.x), float(p @ stage.z))
    return spec


def synthetic_walker(*, n_frames=100, width=1280, height=720, first_frame=1001,
                     direction_deg=0.0, height_m=1.75, cadence_spm=110.0, motion="curves",
                     clothing=None, noise=0.004, occluder=False, seed=0, camera=None,
                     fps=25.0, flicker=0.0, antialias=2, bvh_path=None) -> SyntheticShot:
    """Render a person walking a straight line through a room, with ground truth.

    Parameters
    ----------
    n_frames : int
        Number of frames N.
    width, height : int
        Image size in pixels.  A given ``camera`` of another size is scaled to
        it (the aspect ratio must match).
    first_frame : int
        Plate number of the first frame (>= 0).
    direction_deg : float
        Angle of the walking line to the image plane: 0 walks side-on from
        left to right, positive angles recede (35 is a typical diagonal).
        The walk is centred below the camera's ``look_at`` point.  Ignored
        when ``camera`` is a :class:`CameraSetup` with a walking line.
    height_m : float
        Body height H in metres.
    cadence_spm : float
        Steps per minute (both sources; the mocap take is played faster or
        slower to reach it).
    motion : {"curves", "mocap"}
        Analytic gait curves (:func:`~walkswap.testing.motion.walking_curves`)
        or the CMU walk take (:func:`~walkswap.testing.motion.mocap_motion`,
        ``bvh_path`` or :func:`default_mocap_path`).
    clothing : dict, optional
        Linear-RGB albedo per part overriding :data:`DEFAULT_CLOTHING`.
    noise : float
        Standard deviation of the per-pixel Gaussian sensor noise, linear units.
    occluder : bool or dict
        ``True`` places a pillar between the camera and the middle of the
        walk; a dict gives ``center`` ([x, z] world ground point) and
        optionally ``shape`` (``"box"``/``"cylinder"``), ``width_m``,
        ``depth_m``, ``height_m``.
    seed : int
        Seeds the noise and flicker only; the scene and the motion do not
        depend on it.
    camera : Camera or CameraSetup, optional
        Default: :func:`default_camera`.  A setup's walking line is used as
        given (``q0 = 0`` at its origin); its height and fps are replaced by
        ``height_m`` and ``fps``.
    fps : float
        Frame rate.
    flicker : float
        Relative standard deviation of a global per-frame gain (0 = none).
    antialias : int
        Sub-samples per pixel along each axis (1 = aliased edges; 2 renders
        at twice the size and box-filters).
    bvh_path : str or os.PathLike, optional
        BVH file for ``motion="mocap"``.

    Returns
    -------
    SyntheticShot

    Raises
    ------
    InputError
        ``motion="mocap"`` and the BVH file is missing or malformed.
    RenderError
        No offscreen OpenGL context could be created.
    """
    n = int(n_frames)
    if n < 1:
        raise ValueError(f"n_frames: expected at least 1, got {n_frames!r}")
    first = int(first_frame)
    if first < 0:
        raise ValueError(f"first_frame: expected a non-negative frame number, got {first_frame!r}")
    width, height = int(width), int(height)
    if width < 16 or height < 16:
        raise ValueError(f"width, height: expected at least 16 px, got {width}x{height}")
    direction_deg = float(direction_deg)
    if not -80.0 <= direction_deg <= 80.0:
        raise ValueError(f"direction_deg: expected -80 to 80 degrees, got {direction_deg}")
    if not 60.0 <= float(cadence_spm) <= 180.0:
        raise ValueError(f"cadence_spm: expected 60 to 180 steps per minute, got {cadence_spm}")
    if motion not in ("curves", "mocap"):
        raise ValueError(f"motion: expected 'curves' or 'mocap', got {motion!r}")
    noise, flicker = float(noise), float(flicker)
    if not (math.isfinite(noise) and noise >= 0):
        raise ValueError(f"noise: expected a non-negative standard deviation, got {noise!r}")
    if not (math.isfinite(flicker) and 0 <= flicker < 0.5):
        raise ValueError(f"flicker: expected 0 <= flicker < 0.5, got {flicker!r}")
    if int(seed) < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    antialias = int(antialias)
    if not 1 <= antialias <= 4:
        raise ValueError(f"antialias: expected 1 to 4 sub-samples per axis, got {antialias!r}")
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: expected a positive frame rate, got {fps!r}")
    colours = _check_clothing(clothing)

    walk = None
    if camera is None:
        cam = default_camera(width, height)
    else:
        if isinstance(camera, CameraSetup):
            walk = camera.walk
            cam = camera.camera
        elif isinstance(camera, Camera):
            cam = camera
        else:
            raise ValueError("camera: expected a Camera or CameraSetup, "
                             f"got {type(camera).__name__}")
        if (cam.width, cam.height) != (width, height):
            factor = width / cam.width
            if abs(cam.height * factor - height) > 0.5:
                raise ValueError(f"width, height: {width}x{height} does not have the aspect "
                                 f"ratio of the camera ({cam.width}x{cam.height})")
            cam = cam.scaled(factor)

    if motion == "curves":
        params = _motion.walking_curves(n, fps=fps, cadence_spm=cadence_spm, height_m=height_m)
    else:
        path = Path(bvh_path) if bvh_path is not None else default_mocap_path()
        if not path.is_file():
            raise InputError("mocap take not found (motion='mocap' needs the CMU walk BVH)",
                             path=path)
        params = _motion.mocap_motion(path, fps=fps, height_m=height_m, n_frames=n,
                                      cadence_spm=cadence_spm)
    stage = _stage_for(cam)
    q_mid = 0.5 * (params[0, 0] + params[-1, 0])
    if walk is None:
        th = math.radians(direction_deg)
        direction = math.cos(th) * stage.x - math.sin(th) * stage.z
        walk = WalkLine(stage.origin - q_mid * direction, direction)
    setup = CameraSetup(camera=cam, walk=walk, height_m=float(height_m), fps=fps,
                        estimated=False)
    joints = _motion.forward_kinematics(params, height_m=height_m, walk=walk)
    stance = _motion.stance_from_params(params, height_m=height_m)
    frames = tuple(range(first, first + n))
    footholds = _motion.footholds_from_joints(joints, stance, frames)
    occ = _occluder_spec(occluder, stage, cam, walk, q_mid)

    poses = tuple(_part_poses(joints, walk, i) for i in range(n))
    renderer = _Renderer(cam, stage, _walker_parts(float(height_m)), colours, occ, antialias,
                         poses)
    occ_mask = None if renderer.occluder_coverage is None else renderer.occluder_coverage >= 0.5
    shot = SyntheticShot(setup=setup, frame_numbers=frames, params=params, joints3d=joints,
                         stance=stance, footholds=footholds, occluder_mask=occ_mask,
                         noise=noise, flicker=flicker, seed=int(seed), clothing=colours,
                         motion=motion, _renderer=renderer, _poses=poses,
                         _plate=renderer.plate)
    return shot
