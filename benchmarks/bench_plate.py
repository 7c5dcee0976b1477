"""Benchmark the clean-plate models and the matte against OpenCV's MOG2.

Run from the repository root::

    .venv/bin/python benchmarks/bench_plate.py            # full run, writes plate_results.md
    .venv/bin/python benchmarks/bench_plate.py --quick    # smoke run, prints only

What is timed
-------------
* Frames are synthetic (a textured room-like background, a walker-sized
  blob crossing it, Gaussian sensor noise of 0.004 linear), generated before
  any timing and cycled from a pool; generation is never timed.
* histogram-mode / median: both passes of ``build_plate`` on (H, W, 3)
  float32 linear frames (quantisation included), frames/s = frames of the
  shot / total time (so a two-pass model is charged for both passes), with
  the compiled (numba) kernels; ``histogram-mode (numpy)`` is the same
  model on its numpy path (``WALKSWAP_NO_JIT=1``), whose plate must be
  identical (checked here too).
* JIT start-up: a fresh interpreter builds a small plate with an empty
  numba cache (compiling) and then again with the cache filled (a rerun);
  the time reported is the import of the kernels plus the first plate.
* MOG2: ``cv2.createBackgroundSubtractorMOG2()`` (default parameters)
  ``apply`` on every frame plus one ``getBackgroundImage`` at the end, on
  uint8 BGR frames converted from the same float frames before timing
  (the conversion is not timed, which favours MOG2).
* matte: ``iter_mattes`` with default options against the histogram plate.
* Each measurement is repeated (interleaved across contenders) and the
  fastest repeat is reported, because other processes on a shared machine
  only ever make a run slower.  Timed by the process's CPU time by default
  (``--clock cpu``: with one thread each it is the work done, and a busy
  machine does not count), or wall-clock time (``--clock wall``).
  ``cv2.setNumThreads`` and the models' ``threads`` option are set to the
  same ``--threads`` value for everything.
* Peak memory: one child process per model builds a plate from 300 frames
  of 1920x1080 (generated on the fly, never stored) and reports its peak
  RSS (``VmHWM``; ``ru_maxrss`` would include the parent's memory at fork);
  the same child's peak before the model starts is reported as the
  baseline (interpreter, numpy, cv2 and the frame generator).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import tempfile
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

import walkswap.background.histogram as histogram
from walkswap.background import HistogramModeBackground, MedianBackground, build_plate
from walkswap.io.color import linear_to_srgb_codes
from walkswap.matte import MatteOptions, iter_mattes

HERE = Path(__file__).resolve().parent
MODELS = {"histogram-mode": HistogramModeBackground, "median": MedianBackground}
CONTENDERS = ("histogram-mode", "histogram-mode (numpy)", "median", "MOG2", "matte")


class ShotGenerator:
    """Cheap synthetic frames: textured background, a moving blob, sensor noise."""

    def __init__(self, width, height, n_frames, *, seed=0, noise=0.004, noise_pool=4):
        rng = np.random.default_rng(seed)
        coarse = rng.uniform(0.03, 0.7, (height // 16 + 1, width // 16 + 1, 3)).astype(np.float32)
        smooth = cv2.resize(coarse, (width, height), interpolation=cv2.INTER_CUBIC)
        fine = 1.0 + 0.15 * rng.standard_normal((height, width, 1)).astype(np.float32)
        self.background = np.clip(smooth * fine, 0.0, None).astype(np.float32)
        self.noise = [np.float32(noise) * rng.standard_normal((height, width, 3), dtype=np.float32)
                      for _ in range(noise_pool)]
        self.n_frames = n_frames
        self.width, self.height = width, height
        self.blob_h, self.blob_w = int(0.6 * height), int(0.12 * width)

    def frame(self, i: int) -> np.ndarray:
        f = self.background + self.noise[i % len(self.noise)]
        # The blob walks left to right across the shot and never stops.
        x = int((self.width - self.blob_w) * i / max(1, self.n_frames - 1))
        y = self.height - self.blob_h - self.height // 10
        f[y:y + self.blob_h, x:x + self.blob_w] = (0.35, 0.12, 0.08)
        f[y:y + self.blob_h // 5, x + self.blob_w // 4:x + 3 * self.blob_w // 4] = (0.6, 0.4, 0.3)
        return f

    def frames(self):
        for i in range(self.n_frames):
            yield 1001 + i, self.frame(i)


def warm_memory(nbytes=1 << 30):
    # On a VM the first touch of fresh memory costs far more than later
    # touches; pay it once here so that no model is charged for it.
    block = np.ones(nbytes, np.uint8)
    del block


CLOCK = time.perf_counter


def best_of(repeat, fn):
    times = []
    for _ in range(repeat):
        t0 = CLOCK()
        fn()
        times.append(CLOCK() - t0)
    return min(times)


@contextlib.contextmanager
def numpy_path():
    """Models built inside run their numpy path (what WALKSWAP_NO_JIT=1 does)."""
    saved = histogram._load_jit
    histogram._load_jit = lambda: None
    try:
        yield
    finally:
        histogram._load_jit = saved


def time_models(width, height, n_frames, pool, repeat, threads):
    gen = ShotGenerator(width, height, pool)
    frames = [f for _, f in gen.frames()]
    shot = [(1001 + i, frames[i % pool]) for i in range(n_frames)]
    bgr = [cv2.cvtColor(linear_to_srgb_codes(f, 8), cv2.COLOR_RGB2BGR) for f in frames]
    plates = {}

    def plate_run(name):
        def run():
            plates[name] = build_plate(MODELS[name](threads=threads), lambda: iter(shot))
        return run

    def mog2():
        sub = cv2.createBackgroundSubtractorMOG2()
        for i in range(n_frames):
            sub.apply(bgr[i % pool])
        sub.getBackgroundImage()

    def numpy_run():
        with numpy_path():
            plates["histogram-mode (numpy)"] = build_plate(
                HistogramModeBackground(threads=threads), lambda: iter(shot))

    def matte():
        for _ in iter_mattes(iter(shot), plates["histogram-mode"], MatteOptions()):
            pass

    runs = {name: plate_run(name) for name in MODELS}
    runs["histogram-mode (numpy)"] = numpy_run
    runs["MOG2"] = mog2
    runs["matte"] = matte
    best = dict.fromkeys(runs, float("inf"))
    for fn in runs.values():
        fn()  # warm-up (allocator, page faults, lazy imports)
    # Repeats are interleaved, so a burst of load from elsewhere slows one
    # repeat of every contender rather than all repeats of one.
    for _ in range(repeat):
        for name, fn in runs.items():
            best[name] = min(best[name], best_of(1, fn))
    results = {name: n_frames / t for name, t in best.items()}
    results["identical"] = bool(np.array_equal(plates["histogram-mode"],
                                               plates["histogram-mode (numpy)"]))
    err = plates["histogram-mode"] - gen.background
    results["plate_psnr_db"] = float(10 * np.log10(1.0 / np.mean(err.astype(np.float64) ** 2)))
    return results


def child_startup(width, height):
    """Run in a child process: seconds to import the kernels and build a small plate."""
    t0, c0 = time.perf_counter(), time.process_time()
    jit = histogram._load_jit()
    gen = ShotGenerator(width, height, 4)
    model = HistogramModeBackground()
    build_plate(model, gen.frames)
    print(json.dumps({"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0,
                      "jit": jit is not None and model._jit is not None}))


def measure_startup():
    """JIT start-up with an empty numba cache (first run) and with it filled (rerun)."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("first run (compiles)", "rerun (cached)"):
            cmd = [sys.executable, __file__, "--child-startup", "--width", "64",
                   "--height", "48"]
            done = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
            out[label] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def peak_rss_mib():
    """This process's peak resident set (MiB) since it started its program.

    ``VmHWM`` rather than ``ru_maxrss``: Linux carries ``ru_maxrss`` over
    from the forking parent across exec, which would charge the child for
    the parent's memory.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def child_memory(model, width, height, n_frames, threads):
    """Run in a child process: peak RSS (MiB) of one model over a generated shot."""
    cv2.setNumThreads(threads)
    gen = ShotGenerator(width, height, n_frames)
    gen.frame(0)
    base = peak_rss_mib()
    t0 = time.perf_counter()
    if model == "MOG2":
        sub = cv2.createBackgroundSubtractorMOG2()
        for _, f in gen.frames():
            sub.apply(cv2.cvtColor(linear_to_srgb_codes(f, 8), cv2.COLOR_RGB2BGR))
        sub.getBackgroundImage()
    else:
        build_plate(MODELS[model](threads=threads), gen.frames)
    peak = peak_rss_mib()
    print(json.dumps({"model": model, "baseline_mib": base, "peak_mib": peak,
                      "seconds": time.perf_counter() - t0}))


def measure_memory(width, height, n_frames, threads):
    out = {}
    for model in (*MODELS, "MOG2"):
        cmd = [sys.executable, __file__, "--child-memory", model, "--width", str(width),
               "--height", str(height), "--frames", str(n_frames), "--threads", str(threads)]
        done = subprocess.run(cmd, capture_output=True, text=True, check=True)
        out[model] = json.loads(done.stdout.strip().splitlines()[-1])
    return out


def machine():
    from _machine import machine as details  # benchmarks/ is on sys.path when run

    return details()


def markdown(info, timing, memory, args, startup=None):
    from _machine import machine_line  # benchmarks/ is on sys.path when run

    h = timing
    lines = [
        "## Clean plate and matte (benchmarks/bench_plate.py)",
        "",
        machine_line(info) + ". "
        f"`cv2.setNumThreads({args.threads})` and `threads={args.threads}` for the models. "
        "The machine is shared with other jobs; each figure is the fastest of "
        f"{args.repeat} repeats, timed by "
        + ("the process's CPU time (one thread each, so CPU time is the work done; "
           "wall-clock time on a loaded machine mostly measures the other jobs)."
           if args.clock == "cpu" else "wall-clock time."),
        "",
        f"Command: `.venv/bin/python benchmarks/bench_plate.py --threads {args.threads}"
        f"{'' if args.clock == 'cpu' else ' --clock wall'}"
        f"{'' if args.repeat == 5 else f' --repeat {args.repeat}'}"
        f"{'' if args.frames == 100 else f' --frames {args.frames}'}`",
        "",
        f"Throughput at {args.width}x{args.height}, {args.frames} frames "
        "(frames of the shot per second; the plate models run two passes):",
        "",
        "| stage | frames/s | vs MOG2 |",
        "|---|---:|---:|",
    ]
    for name in CONTENDERS:
        lines.append(f"| {name if name != 'matte' else 'matte (iter_mattes)'} | "
                     f"{h[name]:.1f} | {h[name] / h['MOG2']:.2f}x |")
    same = "identical to" if h["identical"] else "DIFFERENT from"
    lines += [
        "",
        f"histogram-mode plate PSNR on the benchmark shot: {h['plate_psnr_db']:.1f} dB "
        "(all pixels, against the noise-free background); the compiled plate is "
        f"{same} the numpy path's, bit for bit.  Compiled vs numpy: "
        f"{h['histogram-mode'] / h['histogram-mode (numpy)']:.2f}x.",
        "",
    ]
    if startup:
        lines += ["JIT start-up (fresh interpreter, import of the kernels plus a 64x48 plate):",
                  ""]
        lines += [f"- {label}: {r['cpu_seconds']:.2f} s CPU ({r['seconds']:.2f} s wall)"
                  for label, r in startup.items()]
        lines.append("")
    if memory:
        lines += [
            f"Peak memory, {args.mem_frames} frames of 1920x1080 streamed through one model "
            "in a child process (peak RSS `VmHWM`):",
            "",
            "| model | peak RSS (MiB) | of which before the model (MiB) |",
            "|---|---:|---:|",
        ]
        for name, m in memory.items():
            lines.append(f"| {name} | {m['peak_mib']:.0f} | {m['baseline_mib']:.0f} |")
        lines.append("")
    ratio = h["histogram-mode"] / h["MOG2"]
    verdict = "met" if ratio >= 3 else "not met"
    lines += [
        f"Goal \"histogram-mode plate at least 3x faster than MOG2\": {verdict} "
        f"({ratio:.2f}x with {args.threads} thread(s)).",
        "",
        "Where the time goes: the numpy path makes about ten vectorised passes over the "
        "H*W*3 values per frame and pass (quantising: four cv2 passes; counting: a compare "
        "and an add per hot bin, a miss test and a scatter of the samples outside the hot "
        "bins; refining: one inRange and two masked adds), each bound by memory bandwidth. "
        "The compiled kernels (walkswap/background/_histogram_jit.py, numba) make one "
        "vectorised pass per stage: quantise each frame into the batch buffer, count the "
        "batch stripe by stripe (the hot-bin test and counters for every value, then the "
        "few per cent of misses into histogram rows that stay in cache), and in the "
        "second pass quantise again and sum the samples of the chosen bin.  The misses "
        "(walker, noise tails) are the largest single cost of counting.  What keeps it "
        "under 3x: each pass reads the float32 frame (11 MB at 720p; MOG2 reads its 2.7 MB "
        "uint8 frame, converted before timing), the second pass also reads and writes the "
        "per-value sums, and the ~180 MB histogram's pages are touched afresh on every plate.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="small run (30 frames, 60-frame memory check), print only")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--pool", type=int, default=50, help="distinct frames, cycled")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--mem-frames", type=int, default=300)
    parser.add_argument("--no-memory", action="store_true")
    parser.add_argument("--output", type=Path, default=HERE / "plate_results.md")
    parser.add_argument("--no-startup", action="store_true")
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                        help="time by this process's CPU time (default; fair on a shared "
                             "machine with one thread each) or wall-clock time")
    parser.add_argument("--child-memory", help=argparse.SUPPRESS)
    parser.add_argument("--child-startup", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child_startup:
        child_startup(args.width, args.height)
        return 0
    if args.child_memory:
        child_memory(args.child_memory, args.width, args.height, args.frames, args.threads)
        return 0
    if args.quick:
        args.frames, args.pool, args.repeat, args.mem_frames = 30, 15, 1, 60
    if args.threads > 1 and args.clock == "cpu":
        parser.error("--clock cpu times one thread; use --clock wall with --threads > 1")
    global CLOCK
    CLOCK = time.process_time if args.clock == "cpu" else time.perf_counter
    cv2.setNumThreads(args.threads)
    info = machine()
    memory = None if args.no_memory else measure_memory(1920, 1080, args.mem_frames, args.threads)
    startup = None if args.no_startup else measure_startup()
    warm_memory()
    timing = time_models(args.width, args.height, args.frames, min(args.pool, args.frames),
                         args.repeat, args.threads)
    print(f"{info['cpu']}, {info['cores']} cores, {info['ram']}; cv2 threads {args.threads}")
    print(f"{args.width}x{args.height}, {args.frames} frames:")
    for name in CONTENDERS:
        ratio = timing[name] / timing["MOG2"]
        print(f"  {name:22s} {timing[name]:7.1f} frames/s  ({ratio:.2f}x MOG2)")
    print(f"  plate PSNR {timing['plate_psnr_db']:.1f} dB; compiled plate identical to numpy: "
          f"{timing['identical']}")
    if startup:
        for label, r in startup.items():
            print(f"JIT start-up, {label}: {r['cpu_seconds']:.2f} s CPU, {r['seconds']:.2f} s "
                  f"wall (jit used: {r['jit']})")
    if memory:
        print(f"peak RSS, {args.mem_frames} frames of 1920x1080:")
        for name, m in memory.items():
            print(f"  {name:15s} {m['peak_mib']:7.0f} MiB (baseline {m['baseline_mib']:.0f} MiB, "
                  f"{m['seconds']:.0f} s)")
    if not args.quick:
        args.output.write_text(markdown(info, timing, memory, args, startup))
        print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
