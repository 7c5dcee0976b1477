"""Start-up of the command line: `walkswap --help`, `walkswap track --help` and a tiny track.

Run from the repository root::

    .venv/bin/python benchmarks/bench_startup.py            # writes benchmarks/startup_results.md
    .venv/bin/python benchmarks/bench_startup.py --quick    # 3 runs each, prints only

What is measured
----------------
Each figure is the wall-clock time of a fresh ``python`` process, the
median (and the fastest) of ``--runs`` runs, interleaved so that a burst of
other load on a shared machine spreads over all of them:

* ``python -c pass``: the interpreter's own start, the floor;
* ``python -c "import numpy, cv2, OpenImageIO, fileseq"``: the libraries
  the track command cannot do without (arrays, frame and image reading,
  frame patterns), the floor of ``walkswap track``;
* ``walkswap --help`` and ``walkswap track --help`` (``python -m
  walkswap.cli``);
* the track command's start-up: ``walkswap track`` on a tiny synthetic shot
  (24 frames of 240x135, its true mattes given with ``--matte`` and its
  camera file with ``--camera``), timed from just before the process is
  started to the moment it calls :func:`walkswap.match.track.fit_walkers`,
  i.e. everything before the fit: interpreter, imports, argument checks,
  the camera file, the matcher plugin, reading the 24 mattes;
* the same start-up with SciPy's sparse solver imported first, as the
  stepwise matcher imported it before its smoother took it at the first
  smoothing (what that change saves);
* the same tiny track to its end (process exit), for scale.

Python's bytecode cache is on (``PYTHONPYCACHEPREFIX`` set to a scratch
folder, warmed by one untimed run), as in an installed package; one line
also gives ``walkswap --help`` with no bytecode cache (every module compiled
from source, as where ``PYTHONDONTWRITEBYTECODE`` is set).  The import
times of the track start-up (``python -X importtime``: each module's own
time, summed by top-level package) say where the time goes.
"""

from __future__ import annotations

import argparse
import os
import resource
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

GOAL_S = 0.5
LIBS = "python -c 'import numpy, cv2, OpenImageIO, fileseq'"

# Run in the child: mark the moment the track command reaches its work.
_TRACK_DRIVER = """
import os, sys, time
t_spawn, stop = float(sys.argv[1]), sys.argv[2].startswith("stop")
import walkswap.cli as cli
if sys.argv[2] == "stop-eager-scipy":
    import scipy.sparse, scipy.sparse.linalg
import walkswap.match.track as mt
fit = mt.fit_walkers
def timed(*a, **k):
    sys.stderr.write(f"STARTUP {time.time() - t_spawn:.6f} {time.process_time():.6f}\\n")
    sys.stderr.flush()
    if stop:
        os._exit(0)
    return fit(*a, **k)
mt.fit_walkers = timed
sys.exit(cli.main(sys.argv[3:]))
"""


def _env(pycache) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PYOPENGL_PLATFORM="egl")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if pycache is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        env.pop("PYTHONPYCACHEPREFIX", None)
    else:
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    return env


def _child_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _wall(cmd, env) -> tuple:
    """(wall-clock, CPU) seconds of one run of ``cmd``."""
    c0, t0 = _child_cpu(), time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
    return time.perf_counter() - t0, _child_cpu() - c0


def _track(argv, env, *, stop, eager_scipy=False) -> tuple:
    """(wall, CPU) seconds of one tiny track run: to the fit (``stop``) or to its end.

    ``eager_scipy``: import SciPy's sparse solver first, as the stepwise
    matcher did before its smoother imported it at the first smoothing.
    """
    t_spawn = time.time()
    c0, t0 = _child_cpu(), time.perf_counter()
    mode = ("stop-eager-scipy" if eager_scipy else "stop") if stop else "go"
    proc = subprocess.run([sys.executable, "-c", _TRACK_DRIVER, repr(t_spawn), mode, *argv],
                          env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)
    wall, cpu = time.perf_counter() - t0, _child_cpu() - c0
    if proc.returncode != 0:
        raise SystemExit(f"the tiny track failed:\n{proc.stderr}")
    if stop:
        mark = next(line.split() for line in proc.stderr.splitlines()
                    if line.startswith("STARTUP "))
        return float(mark[1]), float(mark[2])
    return wall, cpu


def _shot(folder: Path) -> dict:
    from walkswap.testing import synthetic_walker

    return synthetic_walker(n_frames=24, width=240, height=135, seed=5).write(folder, fmt="png")


def _importtime(argv, env) -> list:
    """(ms, package) of the track start-up's imports: self times summed by top-level package."""
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", _TRACK_DRIVER,
                           repr(time.time()), "stop", *argv], env=env, cwd=ROOT,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    by_package = {}
    for line in proc.stderr.splitlines():
        if line.startswith("import time:") and "|" in line and "cumulative" not in line:
            own, _cum, name = line.split(":", 1)[1].split("|")
            root = name.strip().split(".")[0]
            by_package[root] = by_package.get(root, 0.0) + int(own) / 1000.0
    return sorted(((ms, name) for name, ms in by_package.items()), reverse=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=9, help="runs of each command (default 9)")
    parser.add_argument("--quick", action="store_true", help="3 runs each, prints only")
    args = parser.parse_args(argv)
    runs = 3 if args.quick else args.runs
    py = sys.executable
    with tempfile.TemporaryDirectory(prefix="walkswap-bench-startup-") as tmp:
        tmp = Path(tmp)
        files = _shot(tmp / "shot")
        track_argv = ["track", files["frames"], "--matte", files["mattes"], "--camera",
                      files["camera"], "-o", str(tmp / "t.json"), "-q"]
        env = _env(tmp / "pycache")
        commands = {
            "python -c pass": [py, "-c", "pass"],
            LIBS: [py, "-c", "import numpy, cv2, OpenImageIO, fileseq"],
            "walkswap --help": [py, "-m", "walkswap.cli", "--help"],
            "walkswap track --help": [py, "-m", "walkswap.cli", "track", "--help"],
        }
        for cmd in commands.values():        # warm the bytecode cache and the page cache
            _wall(cmd, env)
        _track(track_argv, env, stop=False)
        times = {name: [] for name in commands}
        times["walkswap track: start to the fit (tiny shot)"] = []
        eager = "walkswap track: start to the fit, SciPy's sparse solver imported up front"
        times[eager] = []
        times["walkswap track: the whole tiny run"] = []
        for _ in range(runs):
            for name, cmd in commands.items():
                times[name].append(_wall(cmd, env))
            times["walkswap track: start to the fit (tiny shot)"].append(
                _track(track_argv, env, stop=True))
            times[eager].append(_track(track_argv, env, stop=True, eager_scipy=True))
            times["walkswap track: the whole tiny run"].append(
                _track(track_argv, env, stop=False))
        times["walkswap --help, no bytecode cache"] = [
            _wall(commands["walkswap --help"], _env(None)) for _ in range(max(3, runs // 3))]
        imports = _importtime(track_argv, env)

    def med(name, i):
        return statistics.median(t[i] for t in times[name])

    floor = [med("python -c pass", i) for i in (0, 1)]
    lines = [f"## Start-up of the command line (benchmarks/bench_startup.py)", "",
             machine_line(machine()) + ". The machine is shared with other jobs; "
             f"each figure is the median of {runs} fresh processes, interleaved: wall-clock "
             "(and its fastest run), and the process's CPU time (user + system, less "
             "sensitive to the other jobs than wall-clock).", "",
             f"Command: `{shown_command('benchmarks/bench_startup.py', sys.argv[1:])}`", "",
             "| command | wall median (s) | wall fastest (s) | CPU median (s) "
             "| wall above `python -c pass` (s) |",
             "|---|---:|---:|---:|---:|"]
    for name, t in times.items():
        lines.append(f"| {name} | {med(name, 0):.3f} | {min(x[0] for x in t):.3f} "
                     f"| {med(name, 1):.3f} | {med(name, 0) - floor[0]:+.3f} |")
    help_s = med("walkswap --help", 0)
    track_s = med("walkswap track: start to the fit (tiny shot)", 0)
    verdict = "met" if max(help_s, track_s) < GOAL_S else "not met"
    lines += ["", f"Goal \"`walkswap --help` and `walkswap track` start in under {GOAL_S} s\": "
              f"{verdict} by wall-clock (median `--help` {help_s:.3f} s, track to its fit "
              f"{track_s:.3f} s; CPU {med('walkswap --help', 1):.3f} s and "
              f"{med('walkswap track: start to the fit (tiny shot)', 1):.3f} s).",
              "", f"The libraries the track command cannot do without (numpy, OpenCV, "
              f"OpenImageIO, fileseq) take {med(LIBS, 1):.3f} s CPU by themselves here "
              f"({med(LIBS, 0):.3f} s wall); the track start-up adds "
              f"{med('walkswap track: start to the fit (tiny shot)', 1) - med(LIBS, 1):.3f} s "
              f"CPU to them (walkswap's modules, the camera file's YAML, the plugin "
              f"registry's importlib.metadata, the matcher, 24 mattes read).",
              "", "Where the track start-up's import time goes (`python -X importtime`, one "
              "run; each module's own time, summed by top-level package; the ten largest "
              f"of {sum(ms for ms, _ in imports):.0f} ms):", "",
              "| package | ms |", "|---|---:|"]
    lines += [f"| {name} | {ms:.0f} |" for ms, name in imports[:10]]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.quick:
        write_results(HERE / "startup_results.md", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
