"""Peak memory of every stage of `walkswap run` on a 4096x2160 shot.

Run from the repository root::

    .venv/bin/python benchmarks/bench_memory.py                 # 300 frames of 4096x2160
    .venv/bin/python benchmarks/bench_memory.py --frames 40     # shorter, same size
    .venv/bin/python benchmarks/bench_memory.py --quick         # 12 frames of 1024x540, prints only

What is measured
----------------
* The shot: the synthetic walker behind a pillar (``synthetic_walker``, as in
  ``bench_run.py``), ``--frames`` frames of ``--width`` x ``--height``
  written once as 8-bit PNG frames with its camera file and cached in the
  temp directory (``--cache-dir``; generating it is not timed).
* Each stage of the job's defaults run alone, one after the other, as
  ``python -m walkswap.cli run JOB --stage NAME -q`` in a child process (a
  stage run alone is one process): its wall time and its peak resident set
  (``ru_maxrss`` of that child, from ``os.wait4`` in a small launcher
  process: the high-water mark of the process, file pages it touched
  included).  With ``--jobs N`` each of
  the N workers holds its own frames.
* The goal (issue 14): at most 4 GB peak RSS for 300 frames of 4096x2160
  through plate, matte, track and composite.  A stage whose memory grows
  with the shot's length shows it as the ratio to a run with fewer frames
  (``--compare-frames``).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

from bench_run import JOB, ensure_shot  # noqa: E402

GOAL_MIB = 4096
STAGES = ("plate", "matte", "track", "refine", "occlusion", "composite", "preview")


# Linux carries a process's peak RSS across exec, and a forked child starts
# from its parent's: a child forked from this (large) process would report
# at least this process's peak.  So a small launcher forks the stage and
# reports the stage's own ru_maxrss (os.wait4) on its last line.
_LAUNCHER = """\
import os, subprocess, sys
proc = subprocess.Popen(sys.argv[1:])
_, status, usage = os.wait4(proc.pid, 0)
print(usage.ru_maxrss, file=sys.stderr)
sys.exit(os.waitstatus_to_exitcode(status))
"""


def run_stage(job: Path, stage: str) -> dict:
    """Run one stage in a child process; its wall seconds and peak RSS (MiB)."""
    cmd = [sys.executable, "-c", _LAUNCHER, sys.executable, "-m", "walkswap.cli", "run",
           str(job), "--stage", stage, "-q"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    lines = proc.stderr.strip().splitlines()
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"stage {stage} failed (exit {proc.returncode}):\n{proc.stderr}")
    return {"wall": wall, "rss_mib": int(lines[-1]) / 1024.0}


def measure(args, frames: int) -> dict:
    ns = argparse.Namespace(**{**vars(args), "frames": frames})
    shot = ensure_shot(ns)
    work = Path(tempfile.mkdtemp(prefix="walkswap-bench-memory-"))
    try:
        out = work / "out"
        job = work / "job.yaml"
        job.write_text(JOB.format(shot=shot, out=out))
        rows = {}
        for stage in STAGES:
            print(f"{frames} frames: {stage} ...", flush=True)
            rows[stage] = run_stage(job, stage)
            print(f"  {rows[stage]['wall']:.1f} s, peak {rows[stage]['rss_mib']:.0f} MiB",
                  flush=True)
        return rows
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
        if not args.keep_shot:
            shutil.rmtree(shot, ignore_errors=True)


def markdown(args, rows, compare) -> str:
    from _machine import machine, machine_line

    info = machine()
    lines = [
        "## Peak memory per stage at 4096x2160 (benchmarks/bench_memory.py)",
        "",
        f"{machine_line(info)}. The machine is shared with other jobs; one run of each.",
        "",
        f"Command: `.venv/bin/python benchmarks/bench_memory.py --frames {args.frames}"
        + (f" --compare-frames {args.compare_frames}" if compare else "") + "`",
        "",
        f"Shot: the synthetic walker behind a pillar, {args.frames} frames of "
        f"{args.width}x{args.height} (8-bit PNG frames and a camera file); job defaults; "
        "each stage alone in a child process (one process); peak RSS = that process's "
        "`ru_maxrss`.",
        "",
    ]
    target = 300
    head = f"| stage | wall s | peak RSS (MiB), {args.frames} frames |"
    rule = "|---|---:|---:|"
    if compare:
        head += (f" peak RSS (MiB), {args.compare_frames} frames | ratio | "
                 f"straight line to {target} frames (MiB) |")
        rule += "---:|---:|---:|"
    lines += [head, rule]
    for stage, r in rows.items():
        line = f"| {stage} | {r['wall']:.1f} | {r['rss_mib']:.0f} |"
        if compare:
            c = compare[stage]["rss_mib"]
            slope = (r["rss_mib"] - c) / (args.frames - args.compare_frames)
            line += (f" {c:.0f} | {r['rss_mib'] / c:.2f} | "
                     f"{r['rss_mib'] + max(0.0, slope) * (target - args.frames):.0f} |")
        lines.append(line)
    if compare:
        lines += ["", f"The last column draws a straight line through the two runs' peaks "
                  f"out to {target} frames: the estimate for a stage that holds the whole "
                  "shot (track: every frame's matte, one byte a pixel, 8.8 MB a frame at "
                  "4096x2160), an upper bound for one whose growth stops. The preview's "
                  "peak is ffmpeg's (a stage's `ru_maxrss` counts the children it waited "
                  "for): libx264 with preset `fast` buffers a look-ahead of about 30 "
                  "frames, so its peak should stop growing past the first few dozen "
                  f"frames (measured: {rows['preview']['rss_mib']:.0f} MiB at "
                  f"{args.frames} frames, {compare['preview']['rss_mib']:.0f} MiB at "
                  f"{args.compare_frames})."]
    peak = max(r["rss_mib"] for r in rows.values())
    worst = max(rows, key=lambda s: rows[s]["rss_mib"])
    verdict = "met" if peak <= GOAL_MIB and args.frames >= 300 and args.width >= 4096 else (
        "not met" if peak > GOAL_MIB else "not shown (a shorter or smaller shot than asked)")
    lines += ["", f"Goal \"300 frames of 4096x2160 within 4 GB peak RSS\": **{verdict}** "
              f"(largest: {worst}, {peak:.0f} MiB at {args.frames} frames of "
              f"{args.width}x{args.height})."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="12 frames of 1024x540; prints, writes no markdown")
    parser.add_argument("--frames", type=int, default=None)
    parser.add_argument("--compare-frames", type=int, default=None,
                        help="also run this many frames, to show which stages grow with "
                             "the shot's length")
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    parser.add_argument("--cache-dir", type=Path,
                        default=Path(tempfile.gettempdir()) / "walkswap-bench-memory")
    parser.add_argument("--out", type=Path, default=None,
                        help="markdown file (default benchmarks/memory_results.md; none "
                             "with --quick)")
    parser.add_argument("--keep", action="store_true", help="keep the output folders")
    parser.add_argument("--keep-shot", action="store_true",
                        help="keep the generated shot in the cache (several GB at 4K)")
    args = parser.parse_args(argv)
    args.frames = args.frames or (12 if args.quick else 300)
    args.width = args.width or (1024 if args.quick else 4096)
    args.height = args.height or (540 if args.quick else 2160)
    out_md = args.out if args.out is not None else (None if args.quick
                                                    else HERE / "memory_results.md")
    rows = measure(args, args.frames)
    compare = measure(args, args.compare_frames) if args.compare_frames else None
    md = markdown(args, rows, compare)
    print()
    print(md)
    if out_md is not None:
        out_md.write_text(md)
        print(f"wrote {out_md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
