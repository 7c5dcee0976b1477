"""`walkswap track --matte` as a user runs it: frames/s wall-clock, process start included.

Run from the repository root::

    .venv/bin/python benchmarks/bench_track_cli.py            # 120 frames of 1280x720, writes track_cli_results.md
    .venv/bin/python benchmarks/bench_track_cli.py --quick    # 40 frames of 640x360, 3 runs, prints only

What is measured
----------------
* The shot: the synthetic walker side-on (``synthetic_walker``,
  ``direction_deg=0``, ``motion="curves"``, ``seed=2``, as bench_track's
  side-on shot), 120 frames of 1280x720, written as 8-bit PNG frames with
  its camera file; its clean plate (``walkswap plate``) and its mattes
  (``walkswap matte``, the default adaptive matte, 8-bit PNG) are made by
  walkswap's own commands.  None of this is timed; it is cached in the temp
  directory (``--cache-dir``; the key is the shot's arguments and the
  walkswap version).
* The command: ``python -m walkswap.cli track FRAMES --matte MATTES
  --camera camera.yaml -o tracks.json -q`` in a fresh process, wall-clock
  from before the process starts to its exit (interpreter, imports, reading
  the 120 mattes, the fit, writing the tracks); frames/s = frames / that
  time.  The median of ``--runs`` runs (and the fastest), interleaved with
  the lines below so that a burst of other load spreads over all of them.
  Python's bytecode cache (in a scratch folder, ``PYTHONPYCACHEPREFIX``,
  with ``PYTHONDONTWRITEBYTECODE`` unset) and numba's kernel cache are warm
  (one untimed run first), as on a user's second shot.
* Where its time goes, from the same runs: the moment the command calls
  :func:`walkswap.match.track.fit_walkers` (start-up and the mattes read)
  and the moment that returns (the fit), marked by a wrapper in the child.
* For comparison, in the same run: the same command with numba's kernels
  switched off (``WALKSWAP_NO_JIT=1``, the numpy fallback, so what the
  compiled kernels bring to the user's wait), and the bare fit in an
  already running process (``fit_track`` on the mattes read back, best of
  the runs): the figure a benchmark of the fit alone reports.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

from _machine import machine, machine_line, shown_command, write_results  # noqa: E402

GOAL_FPS = 50.0
MOONSHOT_FPS = 100.0

# Run in the child: mark when the command reaches the fit and when the fit is done.
_DRIVER = """
import os, sys, time
t_spawn = float(sys.argv[1])
import walkswap.cli as cli
import walkswap.match.track as mt
fit = mt.fit_walkers
def timed(*a, **k):
    sys.stderr.write(f"MARK fit {time.time() - t_spawn:.6f}\\n")
    out = fit(*a, **k)
    sys.stderr.write(f"MARK fitted {time.time() - t_spawn:.6f}\\n")
    return out
mt.fit_walkers = timed
main = cli.main
def marked(argv):
    code = main(argv)
    sys.stderr.write(f"MARK end {time.time() - t_spawn:.6f}\\n")
    return code
cli.main = marked
if hasattr(cli, "entry"):
    cli.entry(sys.argv[2:])      # as the walkswap command ends
sys.exit(cli.main(sys.argv[2:]))  # walkswap before its entry() (for comparisons)
"""


def _env(extra=None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYOPENGL_PLATFORM="egl")
    env.pop("WALKSWAP_NO_JIT", None)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    env.update(extra or {})
    return env


def ensure_shot(args) -> dict:
    """The benchmark shot's files (frames, camera, plate, mattes), made once and cached."""
    import walkswap
    from walkswap.testing import synthetic_walker

    kw = dict(n_frames=args.frames, width=args.width, height=args.height, first_frame=1001,
              direction_deg=0.0, motion="curves", seed=2)
    key = hashlib.sha1(json.dumps({**kw, "walkswap": walkswap.__version__},
                                  sort_keys=True).encode()).hexdigest()[:12]
    folder = args.cache_dir / f"shot-{key}"
    files = {"frames": str(folder / "frames" / "shot.####.png"),
             "camera": str(folder / "camera.yaml"),
             "plate": str(folder / "plate.exr"),
             "mattes": str(folder / "matte" / "matte.####.png")}
    if (folder / "complete").exists():
        print(f"shot: cached in {folder}", flush=True)
        return files
    print(f"shot: generating {args.frames} frames of {args.width}x{args.height}, its plate "
          f"and mattes into {folder} (not timed) ...", flush=True)
    shutil.rmtree(folder, ignore_errors=True)
    synthetic_walker(**kw).write(folder, fmt="png")
    cli = [sys.executable, "-m", "walkswap.cli"]
    subprocess.run(cli + ["plate", files["frames"], "-o", files["plate"], "-q"], check=True,
                   env=_env(), cwd=ROOT)
    subprocess.run(cli + ["matte", files["frames"], "--plate", files["plate"], "-o",
                          files["mattes"], "-q"], check=True, env=_env(), cwd=ROOT)
    (folder / "complete").write_text("ok\n")
    return files


def _track(files, out: Path, env) -> dict:
    """One ``walkswap track --matte`` process: its wall time and the marks inside it."""
    argv = ["track", files["frames"], "--matte", files["mattes"], "--camera", files["camera"],
            "-o", str(out), "-q"]
    t_spawn = time.time()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _DRIVER, repr(t_spawn), *argv], env=env,
                          cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"walkswap track failed (exit {proc.returncode}):\n{proc.stderr}")
    marks = {}
    for line in proc.stderr.splitlines():
        if line.startswith("MARK "):
            _, name, t = line.split()
            marks[name] = float(t)
    return {"wall": wall, **marks}


def _bare_fit(files, runs: int) -> dict:
    """``fit_track`` on the mattes read back, in this process: the fit alone (best of ``runs``)."""
    from walkswap.camera_files import load_camera_file
    from walkswap.io import open_sequence
    from walkswap.match.track import fit_track
    from walkswap.matte import read_mattes

    seq = open_sequence(files["frames"])
    mattes = read_mattes(seq, files["mattes"])
    setup = load_camera_file(files["camera"])
    fit_track(mattes, list(seq.frames), setup)          # numba's import and cache load
    best = float("inf")
    for _ in range(runs):
        t0 = time.perf_counter()
        fit_track(mattes, list(seq.frames), setup)
        best = min(best, time.perf_counter() - t0)
    return {"fit": best, "frames": len(seq.frames)}


def markdown(args, n, times, bare) -> str:
    def med(rows, key):
        return statistics.median(r[key] for r in rows)

    jit, nojit = times["compiled"], times["numpy"]
    wall = med(jit, "wall")
    fps = n / wall
    lines = [
        "## `walkswap track --matte`, process start included (benchmarks/bench_track_cli.py)", "",
        machine_line(machine()) + ". The machine is shared with other jobs; each figure is the "
        f"median of {len(jit)} fresh processes (fastest in brackets); the numpy fallback "
        f"ran {len(nojit)} time(s), interleaved with the first ones.", "",
        f"Command: `{shown_command('benchmarks/bench_track_cli.py', sys.argv[1:])}`", "",
        f"Shot: the synthetic walker side-on, {n} frames of {args.width}x{args.height}, its "
        "mattes made by `walkswap plate` and `walkswap matte` (8-bit PNG) and its camera file "
        "given; `walkswap track FRAMES --matte MATTES --camera camera.yaml -o tracks.json -q`, "
        "wall-clock from before the process starts to its exit; bytecode and kernel caches "
        "warm.", "",
        "| variant | frames/s | wall (s) | start-up + mattes read (s) | fit (s) "
        "| after the fit (s) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name, rows in (("walkswap track (compiled kernels)", jit),
                       ("the same, `WALKSWAP_NO_JIT=1` (numpy fallback)", nojit)):
        w = med(rows, "wall")
        lines.append(
            f"| {name} | {n / w:.1f} ({n / min(r['wall'] for r in rows):.1f}) | {w:.2f} "
            f"| {med(rows, 'fit'):.2f} | {statistics.median(r['fitted'] - r['fit'] for r in rows):.2f} "
            f"| {statistics.median(r['wall'] - r['fitted'] for r in rows):.2f} |")
    lines += [
        f"| `fit_track` alone in a running process (best of {args.runs}) "
        f"| {bare['frames'] / bare['fit']:.1f} | {bare['fit']:.2f} | – | {bare['fit']:.2f} | – |",
        "",
        f"Compiled kernels against the numpy fallback, the whole command: "
        f"{med(nojit, 'wall') / wall:.2f}x.  The command's wall time is "
        f"{wall / bare['fit']:.2f}x the bare fit's.", "",
        f"Goal \"at least {GOAL_FPS:.0f} frames/s wall-clock including process start\": "
        + (f"**met** ({fps:.1f} frames/s)" if fps >= GOAL_FPS
           else f"**not met** ({fps:.1f} frames/s)")
        + f"; the moonshot is {MOONSHOT_FPS:.0f}.", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="40 frames of 640x360, 3 runs; prints, writes no markdown")
    parser.add_argument("--frames", type=int, default=None)
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    parser.add_argument("--runs", type=int, default=None, help="runs of each variant (default 7)")
    parser.add_argument("--numpy-runs", type=int, default=1,
                        help="runs of the WALKSWAP_NO_JIT=1 variant (default 1: it is slow)")
    parser.add_argument("--cache-dir", type=Path,
                        default=Path(tempfile.gettempdir()) / "walkswap-bench-track-cli")
    parser.add_argument("--out", type=Path, default=None,
                        help="markdown file (default benchmarks/track_cli_results.md; none "
                             "with --quick)")
    args = parser.parse_args(argv)
    args.frames = args.frames or (40 if args.quick else 120)
    args.width = args.width or (640 if args.quick else 1280)
    args.height = args.height or (360 if args.quick else 720)
    args.runs = args.runs or (3 if args.quick else 7)
    out_md = args.out if args.out is not None else (None if args.quick
                                                    else HERE / "track_cli_results.md")
    files = ensure_shot(args)
    n = len(list((Path(files["mattes"]).parent).glob("matte.*.png")))
    for f in Path(files["mattes"]).parent.iterdir():     # warm the page cache
        f.read_bytes()
    with tempfile.TemporaryDirectory(prefix="walkswap-bench-track-cli-") as tmp:
        # Python's bytecode cache in a scratch folder, warmed by the untimed
        # runs, as for an installed package: a shell with
        # PYTHONDONTWRITEBYTECODE set would otherwise compile every module
        # whose cache is missing or stale from source in every timed run
        pyc = {"PYTHONPYCACHEPREFIX": str(Path(tmp) / "pycache")}
        envs = {"compiled": _env(pyc), "numpy": _env({**pyc, "WALKSWAP_NO_JIT": "1"})}
        out = Path(tmp) / "tracks.json"
        for env in envs.values():                          # warm the caches, untimed
            _track(files, out, env)
        times = {name: [] for name in envs}
        for i in range(args.runs):
            for name, env in envs.items():
                if name == "numpy" and i >= args.numpy_runs:
                    continue            # the fallback takes a minute a run
                times[name].append(_track(files, out, env))
                r = times[name][-1]
                print(f"run {i + 1} {name}: {r['wall']:.2f} s ({n / r['wall']:.1f} frames/s; "
                      f"fit from {r['fit']:.2f} to {r['fitted']:.2f} s)", flush=True)
    bare = _bare_fit(files, args.runs)
    md = markdown(args, n, times, bare)
    print()
    print(md)
    if out_md is not None:
        write_results(out_md, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
