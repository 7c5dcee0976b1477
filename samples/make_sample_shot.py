"""Write the bundled demo shot: a side-on walk behind a pillar, 1280x720, 100 frames.

Usage::

    python samples/make_sample_shot.py -o samples/shots/demo [--frames 100] [--fmt png]

The camera and the walking line come from ``samples/camera.yaml`` (beside
this script).  The folder receives ``frames/shot.####.png``, the ground
truth under ``truth/`` (clean plate, mattes, occluder mask, motion.json)
and ``camera.yaml``; see :meth:`walkswap.testing.SyntheticShot.write`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from walkswap.camera_files import load_camera_file
from walkswap.errors import WalkswapError
from walkswap.testing import synthetic_walker

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", required=True, help="folder to write the shot into")
    parser.add_argument("--frames", type=int, default=100, help="number of frames (100)")
    parser.add_argument("--first-frame", type=int, default=1001, help="first frame number (1001)")
    parser.add_argument("--fmt", choices=("png", "exr"), default="png",
                        help="image format of frames and background (png)")
    parser.add_argument("--camera", default=str(HERE / "camera.yaml"),
                        help="camera file (samples/camera.yaml)")
    parser.add_argument("--no-occluder", action="store_true", help="leave the pillar out")
    parser.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    args = parser.parse_args(argv)
    try:
        setup = load_camera_file(args.camera)
        start = time.perf_counter()
        with synthetic_walker(n_frames=args.frames, first_frame=args.first_frame,
                              width=setup.camera.width, height=setup.camera.height,
                              camera=setup, height_m=setup.height_m or 1.75, fps=setup.fps,
                              occluder=not args.no_occluder, seed=args.seed) as shot:
            paths = shot.write(args.output, fmt=args.fmt)
        elapsed = time.perf_counter() - start
    except WalkswapError as exc:
        print(f"make_sample_shot: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.frames} frames in {elapsed:.1f} s:")
    for key, value in paths.items():
        if value is not None:
            print(f"  {key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
