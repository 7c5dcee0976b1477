"""The avatar's colour is float end to end: no 8-bit buffer, no gamma, no banding.

The reference is pyrender's own PBR shading (its ``mesh.frag``: Lambert
diffuse plus a GGX/Smith/Schlick specular term, ambient on the base colour)
evaluated in numpy on the *analytic* sphere that the render's icosphere
approximates: ray through each pixel centre, hit point, radial normal.  A
render through an 8-bit buffer could not match it to better than half a
code value (≈ 2e-3 after decoding at mid-grey) and would have at most 256
levels per channel.
"""

from __future__ import annotations

import numpy as np
import pytest
from avatar_helpers import synthetic_track, write_capsule_rig

from walkswap.avatar import gl as _gl
from walkswap.avatar import load_rig
from walkswap.avatar.render import render_sequence

W = H = 192
F = 260.0
CENTRE = np.array([0.0, 0.0, -4.0])
RADIUS = 1.0
BASE = np.array([0.8, 0.55, 0.3])
LIGHT_DIR = np.array([0.45, -0.6, -0.66])     # travel direction of the light
LIGHT_DIR = LIGHT_DIR / np.linalg.norm(LIGHT_DIR)
INTENSITY = 2.5
AMBIENT = np.array([0.04, 0.05, 0.06])


def _shade_reference(n, v, l, *, base, roughness=1.0, metallic=0.0):
    """pyrender's ``compute_brdf`` plus its ambient term, per pixel, in float64."""
    min_r = 0.04
    roughness = np.clip(roughness, min_r, 1.0)
    c_diff = base * (1 - min_r) * (1.0 - metallic)
    f0 = np.full(3, min_r) * (1 - metallic) + base * metallic
    h = l + v
    h /= np.linalg.norm(h, axis=-1, keepdims=True)
    dot = lambda a, b: np.sum(a * b, axis=-1, keepdims=True)  # noqa: E731
    nl = np.clip(dot(n, l), 0.001, 1.0)
    nv = np.clip(np.abs(dot(n, v)), 0.001, 1.0)
    nh = np.clip(dot(n, h), 0.0, 1.0)
    vh = np.clip(dot(v, h), 0.0, 1.0)
    F_ = f0 + (1.0 - f0) * np.clip(1.0 - vh, 0.0, 1.0) ** 5
    k = (roughness + 1.0) ** 2 / 8.0
    G = nv / (nv * (1 - k) + k) * nl / (nl * (1 - k) + k)
    a2 = roughness ** 4
    D = a2 / (np.pi * (nh ** 2 * (a2 - 1.0) + 1.0) ** 2)
    diffuse = (1.0 - F_) * c_diff / np.pi
    spec = F_ * G * D / (4.0 * nl * nv + 0.001)
    return nl * INTENSITY * (diffuse + spec) + base * AMBIENT


def _sphere_render(linear):
    import trimesh

    pyrender = _gl.import_pyrender("the test")
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=RADIUS)
    material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(*BASE, 1.0),
                                                  metallicFactor=0.0, roughnessFactor=1.0)
    verts = np.asarray(sphere.vertices, np.float32)
    prim = pyrender.Primitive(positions=verts + CENTRE.astype(np.float32),
                              normals=verts / RADIUS, indices=np.asarray(sphere.faces,
                                                                         np.uint32),
                              material=material)
    scene = pyrender.Scene(bg_color=(0, 0, 0, 0), ambient_light=AMBIENT)
    scene.add_node(_gl.stable_node(pyrender, "sphere", mesh=pyrender.Mesh(primitives=[prim])))
    z = -LIGHT_DIR
    x = np.cross((0.0, 1.0, 0.0), z)
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    scene.add_node(_gl.stable_node(pyrender, "light", matrix=pose,
                                   light=pyrender.DirectionalLight(color=(1.0, 1.0, 1.0),
                                                                   intensity=INTENSITY)))
    scene.add(pyrender.IntrinsicsCamera(fx=F, fy=F, cx=W / 2, cy=H / 2, znear=0.05, zfar=100),
              pose=np.eye(4))
    gl = _gl.offscreen(pyrender)
    with _gl.without_multisampling():
        colour, _ = _gl.render_image(gl, scene, W, H, depth=False, linear=linear)
    return np.array(colour)


def _sphere_reference():
    """Analytic shading and a mask of pixels well inside the sphere's disc."""
    x, y = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    d = np.stack([(x - W / 2) / F, -(y - H / 2) / F, -np.ones_like(x)], axis=-1)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    # the ray t d from the camera at the origin meets |p - c| = r at the near root
    dc = d @ CENTRE
    disc = dc * dc - (CENTRE @ CENTRE - RADIUS ** 2)
    t = dc - np.sqrt(np.maximum(disc, 0.0))
    p = t[..., None] * d
    n = (p - CENTRE) / RADIUS
    v = -d
    inside = (disc > 0) & (np.sum(n * v, axis=-1) > 0.35)
    l = np.broadcast_to(-LIGHT_DIR, n.shape)
    return _shade_reference(n, v, l, base=BASE), inside


def test_float_render_matches_the_analytic_shading_to_1e3():
    colour = _sphere_render(linear=True)
    assert colour.dtype == np.float32
    ref, inside = _sphere_reference()
    assert inside.sum() > 8000
    err = np.abs(colour[..., :3][inside] - ref[inside])
    assert err.max() < 1e-3, err.max()
    assert np.all(colour[..., 3][inside] == 1.0)
    # smooth: many more levels than an 8-bit buffer has, over [0, 1]
    red = colour[..., 0][inside]
    assert red.min() < 0.1 and red.max() > 0.6
    assert len(np.unique(red)) > 4 * 256


def test_the_8bit_path_cannot_meet_that_tolerance():
    # the same scene through pyrender's 8-bit gamma output: the banding the
    # float path removes (this is what the avatar was before)
    colour = _sphere_render(linear=False)
    assert colour.dtype == np.uint8
    ref, inside = _sphere_reference()
    decoded = (colour[..., :3].astype(np.float64) / 255.0) ** 2.2
    assert np.abs(decoded[inside] - ref[inside]).max() > 1e-3
    assert len(np.unique(colour[..., 0][inside])) <= 256


@pytest.mark.slow
def test_avatar_exr_holds_float_colour(tmp_path):
    """The avatar's EXR RGB: > 256 distinct values over [0, 1], equal to the float render."""
    from walkswap.avatar.render import AvatarRenderer
    from walkswap.io import read_layers

    rig = load_rig(write_capsule_rig(tmp_path / "rig"))
    track = synthetic_track()
    frame = int(track.frames[6])
    paths = render_sequence(rig, track, tmp_path / "avatar.####.exr", frames=[frame],
                            width=640)
    layers = read_layers(paths[0])
    # the render EXR's avatar, layered (avatar.R) or unprefixed (R)
    prefix = "avatar." if "avatar.R" in layers else ""
    rgb = np.stack([layers[prefix + c] for c in "RGB"], axis=-1)
    a = layers[prefix + "A"]
    solid = a == 1.0
    assert solid.sum() > 2000
    values = rgb[solid]
    assert values.min() >= 0 and values.max() <= 1.0
    assert len(np.unique(values[:, 0])) > 256
    rgba, _ = AvatarRenderer(rig, track, width=640).render(6)
    # half storage: relative rounding 2**-11
    np.testing.assert_allclose(rgb, rgba[..., :3], atol=1e-3)
