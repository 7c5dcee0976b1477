"""Generate the default avatar: a stylised blue-grey robot with an orange visor.

Run from anywhere::

    python samples/avatars/make_default_avatar.py

It writes ``avatar.yaml`` and ``meshes/*.ply`` into the package's data,
``walkswap/data/avatars/default/`` (low-poly binary PLY with per-vertex
colours, about 100 KB in all), where the installed package finds it as its
default avatar; give a folder as the first argument to write elsewhere.
The robot is deliberately unlike the synthetic walker: a boxy chest wider
than a person's, a helmet head, capsule limbs with dark joint spheres.

Mesh coordinates follow docs/avatar.md: +x the walker's left, +y up, +z
forward, metres, each part's pivot at the origin; limbs hang down (−y) from
their pivot, the torso and the head rise (+y) from theirs.  It is modelled
for a 1.80 m walker with the standard body's segment lengths; posing
rescales every segment to the tracked body's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
import yaml

from walkswap.body.model import BodyModel

H = 1.80  # the height the robot is modelled at (m)

# linear-RGB albedo
BODY = (0.20, 0.28, 0.40)     # blue-grey shell
JOINT = (0.035, 0.037, 0.045)  # gunmetal joints
ORANGE = (0.95, 0.30, 0.02)
LIGHT = (0.55, 0.60, 0.66)    # pale panels

# segment lengths: the standard body model's (docs/body-model.md)
_B = BodyModel(H)
TORSO = _B.torso_length
NECK_TO_HEAD = _B.neck_to_head
UPPER_ARM, FOREARM = _B.upper_arm_length, _B.forearm_length
THIGH, SHANK = _B.thigh_length, _B.shank_length
HAND = _B.hand_reach
ANKLE_H, TOE = _B.ankle_height, _B.toe_forward
SHOULDER_HALF = _B.shoulder_width / 2.0
HIP_HALF = _B.hip_joint_offset


def _coloured(mesh, rgb, *, hard=False):
    """A copy of ``mesh`` with one vertex colour; ``hard`` unmerges it for flat facets."""
    mesh = mesh.copy()
    if hard:
        mesh.unmerge_vertices()
    c = np.clip(np.rint(np.asarray(rgb) * 255), 0, 255).astype(np.uint8)
    mesh.visual.vertex_colors = np.tile(np.append(c, 255), (len(mesh.vertices), 1))
    return mesh


def box(size, centre, rgb):
    m = trimesh.creation.box(extents=size)
    m.apply_translation(centre)
    return _coloured(m, rgb, hard=True)


def hull(points, rgb):
    return _coloured(trimesh.convex.convex_hull(np.asarray(points, float)), rgb, hard=True)


def sphere(radius, centre, rgb):
    m = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    m.apply_translation(centre)
    return _coloured(m, rgb)


def cylinder_y(radius, y0, y1, rgb, sections=16):
    m = trimesh.creation.cylinder(radius=radius, height=abs(y1 - y0), sections=sections)
    m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    m.apply_translation((0.0, (y0 + y1) / 2.0, 0.0))
    return _coloured(m, rgb)


def capsule_down(radius, length, rgb):
    """Capsule along −y from the pivot: its cap centres at y = 0 and y = −length."""
    m = trimesh.creation.capsule(height=length, radius=radius, count=[12, 12])
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    m.apply_translation((0.0, -length / 2.0, 0.0))
    return _coloured(m, rgb)


def rect(y, w, d, z=0.0):
    return [(sx * w / 2, y, z + sz * d / 2) for sx in (-1, 1) for sz in (-1, 1)]


def parts():
    """name -> (list of coloured meshes, rig entry without 'mesh')."""
    glossy = {"metallic": 0.25, "roughness": 0.32}
    out = {}
    head_y = NECK_TO_HEAD
    out["head"] = ([
        cylinder_y(0.035, -0.02, 0.10, JOINT),
        hull(rect(head_y - 0.105, 0.17, 0.19) + rect(head_y + 0.07, 0.22, 0.24)
             + rect(head_y + 0.125, 0.17, 0.19), BODY),
        # the visor wraps round the front half of the helmet: seen side-on too
        box((0.232, 0.06, 0.15), (0.0, head_y + 0.02, 0.052), ORANGE),
        cylinder_y(0.008, head_y + 0.12, head_y + 0.19, JOINT, sections=8),
        sphere(0.018, (0.0, head_y + 0.195, 0.0), ORANGE),
        box((0.03, 0.07, 0.07), (0.115, head_y, -0.05), LIGHT),
        box((0.03, 0.07, 0.07), (-0.115, head_y, -0.05), LIGHT),
    ], {"length": NECK_TO_HEAD, **glossy})
    chest = (rect(0.10, 0.27, 0.18) + rect(0.30, 0.40, 0.25, 0.01)
             + rect(TORSO - 0.03, 0.44, 0.24) + rect(TORSO + 0.06, 0.30, 0.18))
    out["torso"] = ([
        cylinder_y(0.10, -0.02, 0.14, JOINT),
        hull(chest, BODY),
        box((0.20, 0.10, 0.03), (0.0, 0.33, 0.13), ORANGE),
        box((0.24, 0.03, 0.02), (0.0, 0.22, 0.105), LIGHT),
        sphere(0.06, (SHOULDER_HALF, TORSO, 0.0), JOINT),
        sphere(0.06, (-SHOULDER_HALF, TORSO, 0.0), JOINT),
    ], {"length": TORSO, **glossy})
    out["pelvis"] = ([
        hull(rect(-0.09, 0.24, 0.17) + rect(0.03, 0.31, 0.21), BODY),
        sphere(0.062, (HIP_HALF, -0.05, 0.0), JOINT),
        sphere(0.062, (-HIP_HALF, -0.05, 0.0), JOINT),
    ], {"length": 2 * HIP_HALF, **glossy})
    for s in "lr":
        out[f"upper_arm_{s}"] = ([capsule_down(0.045, UPPER_ARM, BODY),
                                  sphere(0.048, (0.0, -UPPER_ARM, 0.0), JOINT)],
                                 {"length": UPPER_ARM, **glossy})
        out[f"forearm_{s}"] = ([capsule_down(0.038, FOREARM, BODY),
                                cylinder_y(0.042, -0.09, -0.06, ORANGE),
                                sphere(0.034, (0.0, -FOREARM, 0.0), JOINT)],
                               {"length": FOREARM, **glossy})
        out[f"hand_{s}"] = ([box((0.05, 0.11, 0.085), (0.0, -0.065, 0.005), JOINT)],
                            {"length": HAND, "metallic": 0.4, "roughness": 0.4})
        out[f"thigh_{s}"] = ([capsule_down(0.068, THIGH, BODY),
                              sphere(0.066, (0.0, -THIGH, 0.0), JOINT)],
                             {"length": THIGH, **glossy})
        out[f"shank_{s}"] = ([capsule_down(0.056, SHANK, BODY),
                              box((0.08, 0.09, 0.03), (0.0, -0.07, 0.058), ORANGE)],
                             {"length": SHANK, **glossy})
        out[f"foot_{s}"] = ([sphere(0.045, (0.0, 0.0, 0.0), JOINT),
                             hull(rect(-ANKLE_H, 0.11, 0.27, 0.065)
                                  + rect(-ANKLE_H + 0.055, 0.10, 0.17, 0.03), JOINT)],
                            {"length": float(np.hypot(ANKLE_H, TOE)), "metallic": 0.4,
                             "roughness": 0.45})
    return out


HEADER = """\
# walkswap default avatar: a blue-grey robot with an orange visor.
# Generated by samples/avatars/make_default_avatar.py; format: docs/avatar.md.
# Mesh coordinates: +x the walker's left, +y up, +z forward (m); pivots at the
# origin; colours are per-vertex in the PLY files (linear albedo).
"""


#: Where the default avatar lives: package data of walkswap, beside samples/.
DEFAULT_DIR = Path(__file__).resolve().parents[2] / "walkswap" / "data" / "avatars" / "default"


def main(directory=None):
    root = Path(directory) if directory is not None else DEFAULT_DIR
    (root / "meshes").mkdir(parents=True, exist_ok=True)
    entries = {}
    for name, (meshes, entry) in parts().items():
        rel = f"meshes/{name}.ply"
        trimesh.util.concatenate(meshes).export(str(root / rel), file_type="ply")
        entries[name] = {"mesh": rel, "pivot": [0.0, 0.0, 0.0],
                         **{k: round(float(v), 6) for k, v in entry.items()}}
    text = HEADER + yaml.safe_dump({"name": "default-robot", "units": "m", "parts": entries},
                                   sort_keys=False)
    (root / "avatar.yaml").write_text(text, encoding="utf-8")
    return root


if __name__ == "__main__":
    import sys

    print(main(sys.argv[1] if len(sys.argv) > 1 else None))
