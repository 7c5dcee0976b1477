"""Avatar rendering speed: frames/s of the default avatar at 1280x720 and 1920x1080.

Run: ``.venv/bin/python benchmarks/bench_render.py [--quick] [--out benchmarks/render_results.md]``

The track is the true motion of a synthetic walk (no matching involved);
the renderer is pyrender on Mesa's software EGL (llvmpipe) — this machine
has no GPU.  Timed: posing + drawing + reading back + the antialiasing box
filter, per frame, after one warm-up frame; writing files is not included.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
REPO = Path(__file__).resolve().parents[1]


def _track(n):
    from walkswap.match.base import MatchResult
    from walkswap.match.track import result_to_track
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=n, width=320, height=180, seed=0)
    result = MatchResult(params=np.array(shot.params), scores=np.ones(n),
                         reasons=(None,) * n, stance=tuple(shot.stance))
    return result_to_track(result, shot.frame_numbers, shot.setup,
                           matcher={"name": "truth", "options": {}, "version": None},
                           source={"pattern": None, "first_frame": shot.frame_numbers[0],
                                   "last_frame": shot.frame_numbers[-1], "width": 320,
                                   "height": 180, "fps": shot.setup.fps})


def main(argv=None) -> int:
    from _machine import machine

    from walkswap.avatar import AvatarRenderer, load_rig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 frames, 1280x720 only")
    ap.add_argument("--out", help="write the markdown section here")
    args = ap.parse_args(argv)
    n = 10 if args.quick else 30
    track = _track(n + 1)
    rig = load_rig(REPO / "samples" / "avatars" / "default" / "avatar.yaml")
    sizes = [(1280, 720)] + ([] if args.quick else [(1920, 1080)])
    rows = []
    for w, h in sizes:
        for aa in (1, 2):
            r = AvatarRenderer(rig, track, width=w, height=h, antialias=aa)
            r.render(0)                                   # warm-up: scene and buffers
            t0 = time.perf_counter()
            for i in range(1, n + 1):
                r.render(i)
            fps = n / (time.perf_counter() - t0)
            rows.append((w, h, aa, fps))
            print(f"{w}x{h} antialias {aa}x{aa}: {fps:.1f} frames/s")
    m = machine()
    md = ["## Avatar rendering (benchmarks/bench_render.py)", "",
          f"Machine: {m['cpu']}, {m['cores']} cores, {m['ram']} RAM, {m['os']}; Python "
          f"{m['python']}. pyrender on Mesa EGL (llvmpipe, software: no GPU).", "",
          f"Command: `.venv/bin/python benchmarks/bench_render.py{' --quick' if args.quick else ''}`"
          f" ({n} frames of the default avatar; posing, drawing, read-back and the box filter "
          "timed; file writing not).", "",
          "| size | antialias | frames/s |", "|---|---|---:|"]
    md += [f"| {w}x{h} | {aa}x{aa} supersampling | {fps:.1f} |" for w, h, aa, fps in rows]
    md += ["", "Goal: 15 frames/s at 1280x720. The default (2x2 supersampling, i.e. drawing "
           "2560x1440) is bound by software rasterisation on this GPU-less machine."]
    if args.out:
        Path(args.out).write_text("\n".join(md) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
