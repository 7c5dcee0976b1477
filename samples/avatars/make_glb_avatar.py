"""Generate the second sample avatar: a slim wooden artist's mannequin, as GLB files.

Run from anywhere::

    python samples/avatars/make_glb_avatar.py

It writes ``mannequin/rig.yaml`` and ``mannequin/meshes/*.glb`` beside this
script (about 150 KB in all).  Where the default avatar is a boxy robot in
PLY files with vertex colours, this one exercises the GLB path of the rig
loader: every part is a small glTF scene of several meshes, each with its
own material baked in the file (no colours in the rig file):

- pale beech shells with a wood-grain **base-colour texture** (sRGB PNG
  embedded in the GLB, planar UVs) on the head, the chest, the waist and
  the pelvis;
- untextured beech limbs (a PBR base-colour factor);
- dark varnished walnut ball joints (another material in the same file);
- hands with **vertex colours** (COLOR_0: the fingertips darker).

Mesh coordinates follow docs/avatar.md (and glTF: +y up, +z forward, +x
the model's left), metres, each part's pivot at the origin; limbs hang down
(−y) from their pivot, the torso and the head rise (+y) from theirs.  It is
modelled for a 1.80 m walker with the standard body's segment lengths;
posing rescales every segment to the tracked body's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
import yaml
from PIL import Image

from walkswap.body.model import BodyModel

H = 1.80  # the height the mannequin is modelled at (m)

# segment lengths: the standard body model's (docs/body-model.md), as the default avatar
_B = BodyModel(H)
TORSO = _B.torso_length
NECK_TO_HEAD = _B.neck_to_head
UPPER_ARM, FOREARM = _B.upper_arm_length, _B.forearm_length
THIGH, SHANK = _B.thigh_length, _B.shank_length
HAND = _B.hand_reach
ANKLE_H, TOE = _B.ankle_height, _B.toe_forward
SHOULDER_HALF = _B.shoulder_width / 2.0
HIP_HALF = _B.hip_joint_offset

# linear-RGB albedo
BEECH = (0.56, 0.36, 0.19)
WALNUT = (0.10, 0.05, 0.025)


def _grain_texture(size=64, seed=7):
    """A small sRGB wood-grain texture: lengthwise (v) grain lines, a little noise."""
    rng = np.random.default_rng(seed)
    u, v = np.meshgrid(np.linspace(0, 1, size, endpoint=False),
                       np.linspace(0, 1, size, endpoint=False))
    # the grain runs along v (the part's height) and wavers a little
    phase = 9.0 * u + 0.35 * np.sin(2 * np.pi * (2 * v + 0.3 * u)) + 0.15 * np.sin(
        2 * np.pi * 5 * v)
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * phase)
    shade = 0.80 + 0.20 * rings ** 3 + 0.04 * rng.standard_normal((size, size))
    linear = np.clip(np.asarray(BEECH)[None, None, :] * shade[..., None] / 0.9, 0, 1)
    srgb = np.where(linear <= 0.0031308, 12.92 * linear,
                    1.055 * linear ** (1 / 2.4) - 0.055)
    return Image.fromarray(np.rint(srgb * 255).astype(np.uint8), "RGB")


def _pbr(rgb, *, roughness, texture=None, name):
    factor = [1.0, 1.0, 1.0, 1.0] if texture is not None else [*rgb, 1.0]
    return trimesh.visual.material.PBRMaterial(
        name=name, baseColorFactor=factor, baseColorTexture=texture, metallicFactor=0.0,
        roughnessFactor=roughness)


GRAIN = _grain_texture()
WOOD_TEX = _pbr(BEECH, roughness=0.55, texture=GRAIN, name="beech-grain")
WOOD = _pbr(BEECH, roughness=0.55, name="beech")
JOINT = _pbr(WALNUT, roughness=0.3, name="walnut")


def ellipsoid(radii, centre, *, subdivisions=2):
    """An ellipsoid (a scaled icosphere): the mannequin's rounded segments."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    m.apply_scale(radii)
    m.apply_translation(centre)
    return m


def ball(radius, centre):
    return ellipsoid((radius, radius, radius), centre, subdivisions=1 if radius < 0.03 else 2)


def cylinder_y(radius, y0, y1, sections=12):
    m = trimesh.creation.cylinder(radius=radius, height=abs(y1 - y0), sections=sections)
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    m.apply_translation((0.0, (y0 + y1) / 2.0, 0.0))
    return m


def textured(mesh, scale=4.0):
    """Planar UVs (u across, v up the part), so the grain follows the part's height."""
    x, y = mesh.vertices[:, 0], mesh.vertices[:, 1]
    uv = np.stack([0.5 + scale * x, scale * y], axis=1)
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, material=WOOD_TEX)
    return mesh


def plain(mesh, material):
    mesh.visual = trimesh.visual.TextureVisuals(material=material)
    return mesh


def coloured(mesh, top, bottom):
    """Vertex colours graded from ``top`` to ``bottom`` (linear RGB) down the mesh."""
    y = mesh.vertices[:, 1]
    t = ((y.max() - y) / max(np.ptp(y), 1e-9))[:, None]
    rgb = (1 - t) * np.asarray(top) + t * np.asarray(bottom)
    mesh.visual = trimesh.visual.ColorVisuals(
        mesh, vertex_colors=np.column_stack([np.rint(rgb * 255), np.full(len(y), 255)]
                                            ).astype(np.uint8))
    return mesh


def limb(length, r_top, r_bottom):
    """A slim segment hanging down from the pivot: a tapered ellipsoid."""
    m = ellipsoid((1.0, length / 2 + 0.012, 1.0), (0.0, -length / 2, 0.0))
    # taper the girth from r_top at the pivot to r_bottom at the far end
    t = np.clip(-m.vertices[:, 1] / length, 0.0, 1.0)
    r = r_top + (r_bottom - r_top) * t
    m.vertices[:, 0] *= r
    m.vertices[:, 2] *= r
    return m


def parts():
    """name -> (list of meshes with their visuals, rig entry without 'mesh')."""
    out = {}
    out["head"] = ([
        plain(cylinder_y(0.028, -0.03, NECK_TO_HEAD - 0.06), JOINT),
        textured(ellipsoid((0.082, 0.112, 0.098), (0.0, NECK_TO_HEAD + 0.01, 0.008))),
    ], NECK_TO_HEAD)
    out["torso"] = ([
        textured(ellipsoid((0.125, 0.115, 0.085), (0.0, 0.13, 0.0))),
        textured(ellipsoid((0.185, 0.16, 0.105), (0.0, TORSO - 0.13, 0.005))),
        plain(ball(0.046, (SHOULDER_HALF, TORSO - 0.005, 0.0)), JOINT),
        plain(ball(0.046, (-SHOULDER_HALF, TORSO - 0.005, 0.0)), JOINT),
    ], TORSO)
    out["pelvis"] = ([
        textured(ellipsoid((0.145, 0.085, 0.1), (0.0, -0.02, 0.0))),
        plain(ball(0.055, (HIP_HALF, -0.06, 0.0)), JOINT),
        plain(ball(0.055, (-HIP_HALF, -0.06, 0.0)), JOINT),
    ], 2 * HIP_HALF)
    for s in "lr":
        out[f"upper_arm_{s}"] = ([plain(limb(UPPER_ARM, 0.040, 0.032), WOOD),
                                  plain(ball(0.034, (0.0, -UPPER_ARM, 0.0)), JOINT)], UPPER_ARM)
        out[f"forearm_{s}"] = ([plain(limb(FOREARM, 0.032, 0.024), WOOD),
                                plain(ball(0.026, (0.0, -FOREARM, 0.0)), JOINT)], FOREARM)
        out[f"hand_{s}"] = ([coloured(ellipsoid((0.022, 0.062, 0.042), (0.0, -0.058, 0.006),
                                                subdivisions=1), BEECH,
                                      (0.30, 0.18, 0.09))], HAND)
        out[f"thigh_{s}"] = ([plain(limb(THIGH, 0.066, 0.048), WOOD),
                              plain(ball(0.05, (0.0, -THIGH, 0.0)), JOINT)], THIGH)
        out[f"shank_{s}"] = ([plain(limb(SHANK, 0.05, 0.034), WOOD),
                              plain(ball(0.036, (0.0, -SHANK, 0.0)), JOINT)], SHANK)
        # the sole sits on the ground (ankle height below the ankle)
        out[f"foot_{s}"] = ([plain(ellipsoid((0.04, 0.04, 0.118),
                                             (0.0, -ANKLE_H + 0.04, 0.045)), WOOD)],
                            float(np.hypot(ANKLE_H, TOE)))
    return out


HEADER = """\
# walkswap sample avatar: a slim wooden artist's mannequin (GLB parts).
# Generated by samples/avatars/make_glb_avatar.py; format: docs/avatar.md.
# Mesh coordinates: +x the walker's left, +y up, +z forward (m); pivots at the
# origin.  Materials, a wood-grain texture and the hands' vertex colours are
# baked into the GLB files: no colours here.
"""


def glb_bytes(meshes, name) -> bytes:
    scene = trimesh.Scene()
    for k, mesh in enumerate(meshes):
        scene.add_geometry(mesh, geom_name=f"{name}_{k}", node_name=f"{name}_{k}")
    # normals are left out: walkswap recomputes them from the geometry
    return trimesh.exchange.gltf.export_glb(scene, include_normals=False)


def main(directory=None):
    root = (Path(directory) if directory is not None
            else Path(__file__).resolve().parent / "mannequin")
    (root / "meshes").mkdir(parents=True, exist_ok=True)
    entries = {}
    for name, (meshes, length) in parts().items():
        rel = f"meshes/{name}.glb"
        (root / rel).write_bytes(glb_bytes(meshes, name))
        entries[name] = {"mesh": rel, "pivot": [0.0, 0.0, 0.0], "length": round(float(length), 6)}
    text = HEADER + yaml.safe_dump({"name": "mannequin", "units": "m", "parts": entries},
                                   sort_keys=False, default_flow_style=None)
    (root / "rig.yaml").write_text(text, encoding="utf-8")
    return root


if __name__ == "__main__":
    print(main())
