"""`walkswap run` on a 10 s shot: wall time, time per stage, and the I/O floor.

Run from the repository root::

    .venv/bin/python benchmarks/bench_run.py            # 250 frames of 1280x720, writes run_results.md
    .venv/bin/python benchmarks/bench_run.py --quick    # 40 frames of 640x360, prints only

What is measured
----------------
* The shot: the synthetic walker behind a pillar (``synthetic_walker``,
  ``occluder=True``, ``seed=7``, as the demo shot), 250 frames of 1280x720
  at 25 fps (10 s of footage), written once as 8-bit PNG frames with its
  camera file and cached in the temp directory (``--cache-dir``; the key is
  the shot's arguments and the walkswap version).  Generating it is not
  timed.  The frames are read once before timing, so the page cache is warm
  for the run and the floor alike.
* The run: ``python -m walkswap.cli run JOB -q`` in a subprocess on a fresh
  output folder, wall time from start to exit (interpreter start-up and
  imports included) and its CPU time (every process of it), with the job's
  defaults (``--jobs``: one worker per core): histogram-mode plate, matte,
  stepwise track, estimated occlusion, the default avatar, the contact
  shadow, the passes EXR (piz, half; depth float) and composite PNG of
  every frame, and the H.264 preview.  Per-stage seconds are the
  ``seconds`` that ``walkswap-manifest.json`` records for each stage,
  summed over its chunks (worker-seconds: the chunks run side by side).
* The I/O floor: in this process (imports not timed), the time to read
  every plate frame once (``open_sequence(...).read``) and to write the same
  output files with the same writers and codecs: the run's own outputs are
  loaded first (not timed) and written again to another folder with
  ``write_image`` (clean plate EXR, matte and refined matte PNGs, occlusion
  PNG, composite PNGs), ``write_layers`` (the passes EXRs with the job's
  compression and depth storage, and the render EXRs where the run wrote
  any) and the same ``PreviewWriter`` encode of the composite
  frames (its ffmpeg runs beside the writes, as in the run).  The floor is
  what a pipeline that computed nothing would still spend.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def _shot_args(args) -> dict:
    return dict(n_frames=args.frames, width=args.width, height=args.height, first_frame=1001,
                direction_deg=0.0, occluder=True, seed=7, fps=25.0)


def ensure_shot(args) -> Path:
    """The benchmark shot's folder (``frames/shot.####.png``, ``camera.yaml``), cached."""
    import walkswap
    from walkswap.testing import synthetic_walker

    kw = _shot_args(args)
    key = hashlib.sha1(json.dumps({**kw, "walkswap": walkswap.__version__},
                                  sort_keys=True).encode()).hexdigest()[:12]
    folder = args.cache_dir / f"shot-{key}"
    if (folder / "camera.yaml").exists():
        print(f"shot: cached in {folder}", flush=True)
        return folder
    print(f"shot: generating {kw['n_frames']} frames of {kw['width']}x{kw['height']} into "
          f"{folder} (not timed) ...", flush=True)
    t0 = time.perf_counter()
    tmp = folder.with_name(folder.name + f".tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    shot = synthetic_walker(**kw)
    try:
        shot.write(tmp, fmt="png")
    finally:
        shot.close()
    shutil.rmtree(folder, ignore_errors=True)
    os.replace(tmp, folder)
    print(f"shot: generated in {time.perf_counter() - t0:.0f} s", flush=True)
    return folder


JOB = """\
input:
  pattern: {shot}/frames/shot.####.png
camera:
  file: {shot}/camera.yaml
output:
  dir: {out}
"""


def _stage_seconds(entry) -> float:
    """A stage's seconds in the manifest: its record's, or the sum of its chunks'."""
    if "seconds" in entry:
        return float(entry["seconds"])
    return sum(float(c["seconds"]) for c in entry.get("chunks", {}).values())


def run_pipeline(shot: Path, out: Path) -> dict:
    job = out.parent / "job.yaml"
    out.parent.mkdir(parents=True, exist_ok=True)
    job.write_text(JOB.format(shot=shot, out=out))
    cmd = [sys.executable, "-m", "walkswap.cli", "run", str(job), "-q"]
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise SystemExit(f"walkswap run failed (exit {proc.returncode}):\n{proc.stderr}")
    manifest = json.loads((out / "walkswap-manifest.json").read_text())
    from walkswap.pipeline import STAGES

    stages = {name: _stage_seconds(manifest["stages"][name]) for name in STAGES
              if name in manifest["stages"]}
    return {"wall": wall, "cpu": cpu, "stages": stages, "stderr": proc.stderr.strip()}


class _Clock:
    def __init__(self):
        self.parts = {}

    def timed(self, name, fn, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        self.parts[name] = self.parts.get(name, 0.0) + time.perf_counter() - t0
        return out


def io_floor(shot: Path, run_out: Path, floor_out: Path) -> dict:
    """Read the plate frames, write the run's outputs again with the same writers."""
    from walkswap.io import (frame_path, open_sequence, read_image, read_layers, write_image,
                             write_layers)
    from walkswap.io.atomic import atomic_write_bytes
    from walkswap.pipeline import (COMPOSITE_PATTERN, PASSES_PATTERN, PREVIEW_NAME,
                                   RENDER_PATTERN, _PREVIEW_SETTINGS, _read_png_codes)
    from walkswap.preview import PreviewWriter, find_ffmpeg
    from walkswap.tracks import read_tracks

    matte_pattern = os.path.join("matte", "matte.####.png")
    refined_pattern = os.path.join("matte", "refined.####.png")
    for sub in ("matte", "render", "passes", "composite"):
        (floor_out / sub).mkdir(parents=True, exist_ok=True)
    clock = _Clock()
    t_start = time.perf_counter()
    untimed = 0.0

    seq = open_sequence(str(shot / "frames" / "shot.####.png"))
    frames = list(seq.frames)
    for f in frames:
        clock.timed("read plate frames", seq.read, f)

    plate = read_image(run_out / "cleanplate.exr")[0]
    clock.timed("write EXR (clean plate)", write_image, floor_out / "cleanplate.exr", plate)
    occ = read_image(run_out / "occlusion.png")[0]
    clock.timed("write PNG (occlusion, mattes)", write_image,
                floor_out / "occlusion.png", occ[..., 0] > 0.5)
    for name in ("tracks.json", "tracks.bvh"):
        data = (run_out / name).read_bytes()
        clock.timed("write tracks", atomic_write_bytes, floor_out / name, data)
    fps = float(read_tracks(run_out / "tracks.json").setup.fps)

    movie = None
    if find_ffmpeg() is not None and (run_out / PREVIEW_NAME).exists():
        h, w = plate.shape[:2]
        movie = clock.timed("preview encode", PreviewWriter, floor_out / PREVIEW_NAME,
                            width=w, height=h, fps=fps, **_PREVIEW_SETTINGS)
    from walkswap.jobfile import OutputSection

    # the writers and settings the run used: the job's defaults
    o = OutputSection(dir=str(run_out))
    has_render = (run_out / "render").is_dir()
    for f in frames:
        t0 = time.perf_counter()
        matte = read_image(run_out / frame_path(matte_pattern, f))[0][..., 0] > 0.5
        render = read_layers(run_out / frame_path(RENDER_PATTERN, f)) if has_render else None
        passes = read_layers(run_out / frame_path(PASSES_PATTERN, f))
        comp_png = run_out / frame_path(COMPOSITE_PATTERN, f)
        comp = read_image(comp_png)[0]
        codes = _read_png_codes(comp_png)
        untimed += time.perf_counter() - t0
        clock.timed("write PNG (occlusion, mattes)", write_image,
                    floor_out / frame_path(matte_pattern, f), matte)
        refined = run_out / frame_path(refined_pattern, f)
        if refined.exists():
            t0 = time.perf_counter()
            rmatte = read_image(refined)[0][..., 0] > 0.5
            untimed += time.perf_counter() - t0
            clock.timed("write PNG (occlusion, mattes)", write_image,
                        floor_out / frame_path(refined_pattern, f), rmatte)
        if render is not None:
            clock.timed("write EXR (render)", write_layers,
                        floor_out / frame_path(RENDER_PATTERN, f), render)
        clock.timed("write EXR (passes)", write_layers,
                    floor_out / frame_path(PASSES_PATTERN, f), passes,
                    compression=o.compression, depth_channels_float=o.depth == "float")
        clock.timed("write PNG (composites)", write_image,
                    floor_out / frame_path(COMPOSITE_PATTERN, f), comp)
        if movie is not None:
            clock.timed("preview encode", movie.write, codes)
    if movie is not None:
        clock.timed("preview encode", movie.close)
    total = time.perf_counter() - t_start - untimed
    return {"total": total, "parts": clock.parts, "frames": len(frames),
            "preview": movie is not None}


def markdown(args, run: dict, floor: dict) -> str:
    from _machine import machine, machine_line

    m = machine()
    n = floor["frames"]
    wall = run["wall"]
    ratio = wall / floor["total"]
    try:
        ff = subprocess.run(["ffmpeg", "-version"], capture_output=True, text=True,
                            check=True).stdout.splitlines()[0].split()[2]
    except (OSError, subprocess.CalledProcessError, IndexError):
        ff = "not installed"
    stage_sum = sum(run["stages"].values())
    lines = [
        f"## `walkswap run` on a {n / 25:.0f} s shot (benchmarks/bench_run.py)", "",
        machine_line(m) + f", ffmpeg {ff}. pyrender on "
        "Mesa EGL (llvmpipe, software: no GPU). The machine is shared with other jobs; one "
        "run of each.", "",
        f"Command: `.venv/bin/python benchmarks/bench_run.py{' --quick' if args.quick else ''}`",
        "",
        f"Shot: the synthetic walker behind a pillar, {n} frames of {args.width}x{args.height} "
        f"at 25 fps (8-bit PNG frames and a camera file); job defaults (histogram-mode, "
        "stepwise, the matte refined after the track, estimated occlusion, default avatar "
        "drawn in the composite (no render files), contact shadow, the composite over the "
        "shot's own frames with the clean plate under the cleanup matte, passes EXR (piz) + "
        "composite PNG per frame, H.264 preview, the shot's frames decoded once and read "
        "back from the run's decode cache). Page cache warm.", "",
        f"`walkswap run` with `--jobs` left to its default (one worker process per core: "
        f"{m.get('cores', '?')} here); per stage, the seconds its tasks took summed over "
        "the workers (a stage's chunks run side by side, and beside other stages' chunks, "
        "so these add up to more than the wall time).", "",
        "| stage | worker-seconds | ms/frame | share of the sum |", "|---|---:|---:|---:|"]
    for name, sec in run["stages"].items():
        lines.append(f"| {name} | {sec:.1f} | {1000 * sec / n:.0f} | {sec / stage_sum:.0%} |")
    lines += [f"| **sum over the stages** | **{stage_sum:.1f}** | "
              f"**{1000 * stage_sum / n:.0f}** | 100% |",
              f"| **`walkswap run`, wall** | **{wall:.1f}** | **{1000 * wall / n:.0f}** | |",
              f"| `walkswap run`, CPU (user + system, all processes) | {run['cpu']:.1f} | "
              f"{1000 * run['cpu'] / n:.0f} | |", "",
              "I/O floor (read every plate frame once; write the run's outputs again with the "
              "same writers and codecs; no computing):", "",
              "| part | seconds |", "|---|---:|"]
    for name, sec in floor["parts"].items():
        lines.append(f"| {name} | {sec:.1f} |")
    lines += [f"| **I/O floor** | **{floor['total']:.1f}** |", ""]
    parts, st = floor["parts"], run["stages"]
    comp_io = sum(parts.get(k, 0.0) for k in ("write EXR (passes)", "write PNG (composites)",
                                              "preview encode"))
    notes = []
    top = max(st, key=st.get) if st else None
    if top is not None:
        notes.append(f"the {top} stage does {st[top] / stage_sum:.0%} of the work "
                     f"({1000 * st[top] / n:.0f} ms/frame of worker time)")
    if "composite" in st:
        drawn = "reading the render files back" if "render" in st else "drawing the avatar"
        notes.append(f"the composite stage's {st['composite']:.1f} s hold {comp_io:.1f} s of "
                     "writing its files (as the floor writes them: passes EXR, composite PNG, "
                     f"preview), leaving {st['composite'] - comp_io:.1f} s "
                     f"({1000 * (st['composite'] - comp_io) / n:.0f} ms/frame) for reading "
                     f"the shot's frames, the cleanup matte, {drawn}, the contact shadow, the "
                     "layering and the sRGB encoding")
    if "render" in st:
        r_io = parts.get("write EXR (render)", 0.0)
        notes.append(f"the render stage's {st['render']:.1f} s hold {r_io:.1f} s of writing "
                     f"the render EXRs, leaving {st['render'] - r_io:.1f} s for drawing")
    cores = run["cpu"] / wall
    notes.append(f"the run kept {cores:.2f} cores busy on average (CPU {run['cpu']:.1f} s over "
                 f"{wall:.1f} s wall) on a machine shared with other jobs")
    lines += ["Where the time goes: " + "; ".join(notes) + ".", ""]
    goal_time = "met" if wall < 60 else "not met"
    goal_ratio = "met" if ratio <= 1.3 else "not met"
    lines += [f"Goals: under 60 s — **{goal_time}** ({wall:.1f} s); at most 1.3x the I/O floor "
              f"measured in the same run — **{goal_ratio}** ({ratio:.2f}x).", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="40 frames of 640x360; prints, writes no markdown")
    parser.add_argument("--frames", type=int, default=None)
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    parser.add_argument("--cache-dir", type=Path,
                        default=Path(tempfile.gettempdir()) / "walkswap-bench-run")
    parser.add_argument("--out", type=Path, default=None,
                        help="markdown file (default benchmarks/run_results.md; none with "
                             "--quick)")
    parser.add_argument("--keep", action="store_true", help="keep the output folders")
    args = parser.parse_args(argv)
    args.frames = args.frames or (40 if args.quick else 250)
    args.width = args.width or (640 if args.quick else 1280)
    args.height = args.height or (360 if args.quick else 720)
    out_md = args.out if args.out is not None else (None if args.quick
                                                    else HERE / "run_results.md")

    shot = ensure_shot(args)
    from walkswap.io import open_sequence

    seq = open_sequence(str(shot / "frames" / "shot.####.png"))
    for f in seq.frames:            # warm the page cache for both measurements
        (shot / "frames" / f"shot.{f:04d}.png").read_bytes()
    work = Path(tempfile.mkdtemp(prefix="walkswap-bench-run-"))
    try:
        print("run: walkswap run ...", flush=True)
        run = run_pipeline(shot, work / "run" / "out")
        print(f"run: {run['wall']:.1f} s wall; stages " + ", ".join(
            f"{k} {v:.1f} s" for k, v in run["stages"].items()), flush=True)
        if run["stderr"]:
            print(f"run: stderr: {run['stderr']}")
        print("floor: reading the frames and writing the outputs again ...", flush=True)
        floor = io_floor(shot, work / "run" / "out", work / "floor")
        print(f"floor: {floor['total']:.1f} s (" + ", ".join(
            f"{k} {v:.1f} s" for k, v in floor["parts"].items()) + ")", flush=True)
        md = markdown(args, run, floor)
        print()
        print(md)
        if out_md is not None:
            out_md.write_text(md, encoding="utf-8")
            print(f"wrote {out_md}")
    finally:
        if args.keep:
            print(f"outputs kept in {work}")
        else:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    sys.exit(main())
