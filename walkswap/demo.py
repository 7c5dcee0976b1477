"""``walkswap demo``: the whole pipeline on the bundled synthetic sample shot.

The sample shot (a side-on walk behind a pillar, rendered with known motion)
is generated on first use into ``<output>/shot`` and reused afterwards.
"""

from __future__ import annotations

import os
import time

from walkswap.errors import InputError

__all__ = ["DEMO_SHOT", "ensure_demo_shot", "run_demo"]

#: The sample shot: 1280x720, 100 frames from 1001, side-on, behind a pillar.
DEMO_SHOT = dict(n_frames=100, width=1280, height=720, first_frame=1001,
                 direction_deg=0.0, occluder=True, seed=7)


def ensure_demo_shot(directory, *, quiet=False) -> dict:
    """Generate the demo shot into ``directory`` unless it is already there."""
    from walkswap.testing import synthetic_walker

    marker = os.path.join(directory, "camera.yaml")
    paths = {"frames": os.path.join(directory, "frames", "shot.####.png"),
             "camera": marker}
    if os.path.exists(marker):
        return paths
    if not quiet:
        print(f"generating the sample shot in {directory} ...", flush=True)
    shot = synthetic_walker(**DEMO_SHOT)
    written = shot.write(directory, fmt="png")
    paths.update({k: v for k, v in written.items() if isinstance(v, str)})
    return paths


def run_demo(output, *, quiet=False) -> dict:
    """Run plate and matte (and later stages as they land) on the demo shot."""
    from walkswap.cli import run_matte, run_plate
    from walkswap.io import open_sequence
    from walkswap.progress import Progress

    os.makedirs(output, exist_ok=True)
    if not os.access(output, os.W_OK):
        raise InputError("output directory is not writable", path=output)
    t0 = time.monotonic()
    shot = ensure_demo_shot(os.path.join(output, "shot"), quiet=quiet)
    seq = open_sequence(shot["frames"])
    plate_path = os.path.join(output, "cleanplate.exr")
    with Progress("plate", 2 * len(seq), enabled=None if not quiet else False) as bar:
        plate = run_plate(seq, plate_path, progress=bar)
    os.makedirs(os.path.join(output, "matte"), exist_ok=True)
    matte_pattern = os.path.join(output, "matte", "matte.####.png")
    with Progress("matte", len(seq), enabled=None if not quiet else False) as bar:
        run_matte(seq, plate, matte_pattern, progress=bar)
    results = {"shot": shot["frames"], "cleanplate": plate_path, "matte": matte_pattern}
    if not quiet:
        print(f"demo finished in {time.monotonic() - t0:.0f} s; results in {output}:")
        for key, value in results.items():
            print(f"  {key:<11} {value}")
    return results
