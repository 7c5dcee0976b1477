"""A capsule rig of the standard body model, and a synthetic track, for the avatar tests.

Imported by test_pose.py and test_render.py (``from avatar_helpers import ...``).
The rig is the silhouette model of docs/body-model.md built from meshes, with
the limbs *modelled shorter* than the track's body (``LENGTH_FACTOR``), so
that only leg normalisation can make it fit.
"""

from __future__ import annotations

import functools

import numpy as np
import yaml

from walkswap.body import BodyModel
from walkswap.match.base import MatchResult
from walkswap.match.track import result_to_track

H = 1.75
N_FRAMES = 20
FIRST = 1001
LENGTH_FACTOR = 0.85  # the rig's limbs and torso are modelled at 85 % of the track's


@functools.lru_cache(maxsize=1)
def synthetic_track():
    """The PoseTrack a perfect matcher would give for a 20-frame synthetic walk."""
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=N_FRAMES, width=320, height=180, first_frame=FIRST,
                            height_m=H)
    frames = np.asarray(shot.frame_numbers)
    n = len(frames)
    result = MatchResult(params=np.asarray(shot.params, float), scores=np.ones(n),
                         reasons=(None,) * n, stance=tuple(shot.stance))
    source = {"pattern": None, "first_frame": int(frames[0]), "last_frame": int(frames[-1]),
              "width": shot.setup.camera.width, "height": shot.setup.camera.height,
              "fps": shot.setup.fps}
    return result_to_track(result, frames, shot.setup,
                           matcher={"name": "truth", "options": {}, "version": None},
                           source=source)


def expected_points(track, i):
    """Tracked joints of row ``i``, from the track file's own 3D joints, plus the avatar-only
    points (toe and hand centre) by docs/avatar.md's definition."""
    b = BodyModel(track.setup.height_m)
    h = track.setup.height_m
    walk = track.setup.walk
    pts = {name: np.asarray(track.joints3d[name][i]) for name in track.joints3d}
    for s in "lr":
        pts[f"toe_{s}"] = (pts[f"ankle_{s}"] + np.array([0, -0.039 * h, 0])
                           + 0.110 * h * walk.forward)
        fore = pts[f"wrist_{s}"] - pts[f"elbow_{s}"]
        pts[f"hand_{s}"] = pts[f"wrist_{s}"] + 0.060 * h * fore / b.forearm_length
    return pts


def _capsule_down(radius, length, *, start=0.0, taper=(1.0, 1.0)):
    """Capsule whose axis runs from y = -start to y = -(start + length).

    ``taper``: the radius at the top and the bottom end as factors of
    ``radius`` (the hull of the two end spheres, like the silhouette model's
    leg capsules)."""
    import trimesh

    if tuple(taper) != (1.0, 1.0):
        top = trimesh.creation.icosphere(subdivisions=3, radius=radius * taper[0])
        bottom = trimesh.creation.icosphere(subdivisions=3, radius=radius * taper[1])
        top.apply_translation((0.0, -start, 0.0))
        bottom.apply_translation((0.0, -start - length, 0.0))
        return trimesh.convex.convex_hull(np.vstack([top.vertices, bottom.vertices]))
    cap = trimesh.creation.capsule(height=length, radius=radius, count=[24, 24])
    # trimesh's capsule is centred on the origin along z: turn it to -y
    cap.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (1, 0, 0)))
    cap.apply_translation((0.0, -start - length / 2.0, 0.0))
    return cap


def write_capsule_rig(directory, *, height_m=H, length_factor=LENGTH_FACTOR):
    """Write the standard silhouette model as a rig under ``directory``; return the YAML path."""
    import trimesh

    b = BodyModel(height_m)
    k = float(length_factor)
    meshes = directory / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    parts = {}

    def add(name, mesh, length, **extra):
        rel = f"meshes/{name}.obj"
        mesh.export(str(directory / rel))
        parts[name] = {"mesh": rel, "pivot": [0.0, 0.0, 0.0], "length": float(length),
                       "color": [0.6, 0.6, 0.6], **extra}

    head = trimesh.creation.icosphere(subdivisions=3, radius=b.head_radius)
    head.apply_translation((0.0, b.neck_to_head, 0.0))
    neck = _capsule_down(b.neck_radius, b.neck_to_head)
    neck.apply_translation((0.0, b.neck_to_head, 0.0))
    add("head", trimesh.util.concatenate([head, neck]), b.neck_to_head)
    torso = trimesh.creation.cylinder(radius=1.0, height=k * b.torso_length, sections=48)
    torso.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, (1, 0, 0)))
    torso.apply_scale((b.torso_half_width, 1.0, b.torso_half_depth))
    torso.apply_translation((0.0, k * b.torso_length / 2.0, 0.0))
    add("torso", torso, k * b.torso_length)
    # the forearm capsule runs on to the hand's centre, as in the silhouette model
    limbs = {"upper_arm": (b.upper_arm_radius, b.upper_arm_length, 0.0),
             "forearm": (b.forearm_radius, b.forearm_length, b.hand_reach),
             "thigh": (b.thigh_radius, b.thigh_length, 0.0),
             "shank": (b.shank_radius, b.shank_length, 0.0)}
    for s in "lr":
        for name, (r, length, extra) in limbs.items():
            add(f"{name}_{s}", _capsule_down(r, k * (length + extra),
                                             taper=b.taper(f"{name}_radius")), k * length)
        foot = trimesh.creation.capsule(height=b.heel_back + b.toe_reach, radius=b.foot_radius,
                                        count=[16, 16])
        foot.apply_translation((0.0, -b.foot_drop, (b.toe_reach - b.heel_back) / 2.0))
        add(f"foot_{s}", foot, float(np.hypot(b.ankle_height, b.toe_forward)))
    path = directory / "avatar.yaml"
    path.write_text(yaml.safe_dump({"name": "capsules", "parts": parts}, sort_keys=False))
    return path
