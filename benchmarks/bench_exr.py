"""Benchmark the passes EXR writer: compressions, writers, threads, sizes.

Run from the repository root::

    .venv/bin/python benchmarks/bench_exr.py            # writes exr_results.md
    .venv/bin/python benchmarks/bench_exr.py --quick    # 720p only, one repeat, prints only

What is timed
-------------
* One frame of passes as the composite stage writes it: the 15 channels of
  :func:`walkswap.composite.pass_layers` (composite RGBA, clean plate RGB,
  matte, avatar RGBA and Z, occlusion, shadow), built from a frame of the
  synthetic walker shot (its render as the avatar, its background as the
  clean plate, its true matte and occluder), before any timing.
* ``write_layers`` on it, the call the composite stage makes, to a local
  file: the whole call (conversion to half, compression, the write and the
  rename) for each compression and writer:
  ``openexr`` (the OpenEXR bindings, the default writer) with 1 thread and
  with every core, and ``oiio`` (OpenImageIO, the fallback and the writer
  before this benchmark).  Depth stored as float (the default) and as half.
* CPU seconds of the process (all threads) and wall seconds, each the best
  of ``--repeat`` interleaved repeats (other jobs on a shared machine only
  ever slow a repeat down); file size in MB.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
COMPRESSIONS = ("none", "zips", "zip", "piz", "dwaa")


def passes_frame(width: int, height: int) -> dict:
    """The 15 channels of one passes frame, from the synthetic walker shot."""
    import cv2

    from walkswap.composite import pass_layers
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=3, width=width, height=height, occluder=True, seed=7)
    try:
        f = shot.frame_numbers[1]
        img = shot.render_frame(f)
        plate = shot.plate
        alpha = shot.true_alpha(f).astype(np.float32)
        matte = shot.true_matte(f)
        occ = shot.occluder_mask
    finally:
        shot.close()
    rgba = np.dstack([img * alpha[..., None], alpha]).astype(np.float32)
    # metres along the camera axis where the avatar is, 0 elsewhere
    z = np.where(alpha > 0, 4.0 + 0.3 * np.linspace(0.0, 1.0, width)[None, :], 0.0)
    shadow = 0.4 * cv2.GaussianBlur(np.roll(matte.astype(np.float32), height // 60, axis=0),
                                    (0, 0), height / 120)
    comp = np.dstack([img, np.ones_like(alpha)]).astype(np.float32)
    return pass_layers(composite=comp, cleanplate=plate, matte=matte, avatar_rgba=rgba,
                       avatar_z=z.astype(np.float32),
                       occlusion=occ if occ is not None else np.zeros((height, width), bool),
                       shadow=shadow)


def writers(cores: int) -> dict:
    """Name -> a context that makes write_layers use that writer."""
    import contextlib

    from walkswap.io import images

    @contextlib.contextmanager
    def use(openexr: bool, threads: int | None):
        saved = (images._openexr, images.EXR_THREADS)
        if not openexr:
            images._openexr = lambda: None
        images.EXR_THREADS = threads
        try:
            yield
        finally:
            images._openexr, images.EXR_THREADS = saved

    out = {"openexr, 1 thread": lambda: use(True, 1)}
    if cores > 1:
        out[f"openexr, {cores} threads"] = lambda: use(True, cores)
    out["oiio"] = lambda: use(False, None)
    return out


def measure(layers: dict, folder: Path, repeat: int, cores: int) -> list[dict]:
    from walkswap.io import write_layers

    cases = [(w, c, d) for d in ("float", "half") for c in COMPRESSIONS
             for w in writers(cores)]
    best = {case: (float("inf"), float("inf")) for case in cases}
    size = {}
    for _ in range(repeat):
        for case in cases:
            writer, comp, depth = case
            path = folder / f"p-{comp}-{depth}.exr"
            with writers(cores)[writer]():
                c0, w0 = time.process_time(), time.perf_counter()
                write_layers(path, layers, compression=comp, depth_channels_float=depth == "float")
                cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            best[case] = (min(best[case][0], cpu), min(best[case][1], wall))
            size[case] = path.stat().st_size
    return [{"writer": w, "compression": c, "depth": d, "cpu_s": best[(w, c, d)][0],
             "wall_s": best[(w, c, d)][1], "mb": size[(w, c, d)] / 1e6} for w, c, d in cases]


def table(rows: list[dict], depth: str) -> list[str]:
    names = list(dict.fromkeys(r["writer"] for r in rows))
    lines = ["| compression | MB | " + " | ".join(f"{n} CPU s / wall s" for n in names) + " |",
             "|---|---:|" + "---:|" * len(names)]
    for comp in COMPRESSIONS:
        sel = {r["writer"]: r for r in rows if r["compression"] == comp and r["depth"] == depth}
        mb = sel[names[0]]["mb"]
        cells = [f"{sel[n]['cpu_s']:.3f} / {sel[n]['wall_s']:.3f}" for n in names]
        lines.append(f"| {comp} | {mb:.1f} | " + " | ".join(cells) + " |")
    return lines


def markdown(info, results, args) -> str:
    from _machine import machine_line  # benchmarks/ is on sys.path when run

    lines = [
        "## Passes EXR writer (benchmarks/bench_exr.py)",
        "",
        machine_line(info) + ", "
        f"OpenImageIO {info['oiio']}, OpenEXR bindings {info['openexr']}.  The machine is "
        f"shared with other jobs; each figure is the best of {args.repeat} repeats.",
        "",
        f"Command: `{args.shown}`",
        "",
        "One frame of passes (15 channels: composite RGBA, clean plate RGB, matte, avatar "
        "RGBA + Z, occlusion, shadow) written by `write_layers`, colour and alpha as half:",
        "",
    ]
    for (w, h), rows in results.items():
        for depth in ("float", "half"):
            lines += [f"{w}x{h}, depth (`depth.Z`) as {depth}"
                      + (" (the default, `output.depth: float`):" if depth == "float" else ":"),
                      "", *table(rows, depth), ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="720p only, one repeat, print only")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--output", type=Path, default=HERE / "exr_results.md")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(HERE))
    from _machine import machine, shown_command, write_results

    import OpenEXR
    import OpenImageIO

    sizes = [(1280, 720)] if args.quick else [(1280, 720), (1920, 1080)]
    if args.quick:
        args.repeat = 1
    args.shown = shown_command("benchmarks/bench_exr.py", argv if argv is not None
                               else sys.argv[1:])
    info = {**machine(), "oiio": OpenImageIO.__version__,
            "openexr": getattr(OpenEXR, "__version__", "?")}
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in sizes:
            layers = passes_frame(w, h)
            results[(w, h)] = measure(layers, Path(tmp), args.repeat, cores)
            print(f"{w}x{h}:")
            for r in results[(w, h)]:
                print(f"  {r['writer']:18s} {r['compression']:5s} depth {r['depth']:5s} "
                      f"cpu {r['cpu_s']:.3f} s  wall {r['wall_s']:.3f} s  {r['mb']:.1f} MB",
                      flush=True)
    if not args.quick:
        write_results(args.output, markdown(info, results, args))
    return 0


if __name__ == "__main__":
    sys.exit(main())
