"""Tracks built from a synthetic walker's true parameters, for the export tests.

Imported by test_bvh.py and test_gltf.py (``from export_helpers import ...``);
the shot is rendered once per test session (a few seconds).
"""

from __future__ import annotations

import functools
import json
import math
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from walkswap.camera import WalkLine
from walkswap.match.base import MatchResult
from walkswap.match.track import result_to_track

N_FRAMES = 20
FIRST = 1001
FPS = 25.0
DIAGONAL_DEG = 35.0
H = 1.75


@functools.lru_cache(maxsize=1)
def walker_shot():
    """A 20-frame synthetic walk (side-on, left to right) with its ground truth."""
    from walkswap.testing import synthetic_walker

    return synthetic_walker(n_frames=N_FRAMES, width=320, height=180, first_frame=FIRST,
                            fps=FPS, height_m=H)


def build_track(shot=None, *, setup=None, rows=None, params=None):
    """The PoseTrack a perfect matcher would give: the true params, FK joints.

    ``rows`` selects a subset of the shot's frames (to make gaps); ``params``
    replaces the true parameters.
    """
    shot = walker_shot() if shot is None else shot
    setup = shot.setup if setup is None else setup
    frames = np.asarray(shot.frame_numbers)
    params = np.asarray(shot.params if params is None else params, dtype=float)
    stance = tuple(shot.stance)
    if rows is not None:
        rows = np.asarray(rows)
        frames, params = frames[rows], params[rows]
        stance = tuple(stance[i] for i in rows)
    n = len(frames)
    result = MatchResult(params=params, scores=np.ones(n), reasons=(None,) * n, stance=stance)
    source = {"pattern": None, "first_frame": int(frames[0]), "last_frame": int(frames[-1]),
              "width": setup.camera.width, "height": setup.camera.height, "fps": FPS}
    return result_to_track(result, frames, setup,
                           matcher={"name": "truth", "options": {}, "version": None},
                           source=source)


def diagonal_setup(shot=None):
    """The shot's setup with the walking line turned 35° away from the camera."""
    shot = walker_shot() if shot is None else shot
    a = math.radians(DIAGONAL_DEG)
    walk = WalkLine(shot.setup.walk.origin, (math.cos(a), 0.0, -math.sin(a)))
    return replace(shot.setup, walk=walk)


@functools.lru_cache(maxsize=None)
def standard_track(kind: str):
    """``"side"`` (walk along +x) or ``"diagonal"`` (35°) track of the true motion."""
    if kind == "side":
        return build_track()
    return build_track(setup=diagonal_setup())


#: The end of a Blender import script that has set ``arm`` (the imported
#: armature) and ``out`` (a dict with a ``"frames"`` entry): every pose
#: bone's head in world space at ``{frames}``, written as JSON to ``{out}``.
BLENDER_DUMP_POSES = """
for f in {frames!r}:
    bpy.context.scene.frame_set(f)
    out["frames"][str(f)] = {{b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}}
with open({out!r}, "w") as fh:
    json.dump(out, fh)
"""


def run_blender(script, out):
    """Run ``script`` in Debian's Blender, headless; the JSON it wrote to ``out``.

    Skips the test where Blender is not installed.
    """
    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("Blender is not installed (no 'blender' on PATH)")
    proc = subprocess.run([blender, "-b", "--factory-startup", "--python-exit-code", "1",
                           "--python-expr", script], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return json.loads(Path(out).read_text())
