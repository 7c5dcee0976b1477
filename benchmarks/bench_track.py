"""Benchmark the tracking matchers: stepwise against the global baseline.

Run from the repository root::

    .venv/bin/python benchmarks/bench_track.py            # full run, writes track_results.md
    .venv/bin/python benchmarks/bench_track.py --quick    # smoke run, prints only

What is measured
----------------
* Two synthetic shots with ground truth (:func:`walkswap.testing.synthetic_walker`),
  100 frames of 1280x720: side-on with the analytic gait curves
  (``direction_deg=0, motion="curves", seed=2``) and a 35° diagonal with the
  CMU motion-capture walk (``motion="mocap", seed=3``; skipped, with the
  reason printed, where the BVH file is absent).  The mattes come from the
  real stages exactly as ``tests/match/conftest.py`` builds them: the
  histogram-mode clean plate, then :func:`walkswap.matte.compute_matte` on
  every noisy frame -- they are not the true mattes.  Rendering and matting
  are never timed; the result is cached (``.npz``, keyed by the shot
  arguments) in the temp directory so that a rerun starts at once.
* Every matcher runs on the same mattes in the same process: ``stepwise``
  with its defaults and ``global`` at three budgets (layers x particles):
  8 x 120 (its default), 16 x 250, 20 x 800 and 20 x 1600 (the last two
  not with ``--quick``).  frames/s = frames / the ``time.perf_counter`` time of one
  :func:`walkswap.match.track.fit_track` call; evaluations/frame =
  ``track.summary["evaluations"]`` / frames (silhouette evaluations, the
  matchers' own count).
* "Matte given" throughput on the side-on shot: its mattes are written as
  8-bit PNG files (untimed), then each matcher run first reads them back
  with :func:`walkswap.io.open_sequence` (``read_mask`` of every frame, as
  ``walkswap track --matte`` reads them) and fits the mattes it read; the
  read is timed separately, so fit-only and read+fit frames/s come from the
  same run.  The files were just written, so they are read from the page
  cache.
* Accuracy against the true motion (:mod:`walkswap.testing.scoring`): RMSE
  per group under the better global left/right labeling (a binary matte
  cannot tell the legs apart side-on), identity switches, the largest drift
  of a planted ankle within one stance (``stance_sliding`` on the track's
  ankles and stance), mean IoU of the fitted silhouettes (``track.scores``),
  frames fitted.
* The matchers are single-threaded; ``cv2.setNumThreads(--threads)`` is
  set all the same.  A fit shorter than 20 s is repeated (three runs in
  all) and the fastest run is kept, because other jobs on a shared machine
  only ever make a run slower; longer fits run once.  Compare the ratios
  rather than the absolute rates.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

import walkswap  # noqa: E402
from walkswap.camera import parse_camera_dict  # noqa: E402
from walkswap.match.track import fit_track  # noqa: E402
from walkswap.testing import default_mocap_path  # noqa: E402
from walkswap.testing.scoring import score_motion, stance_sliding  # noqa: E402

HERE = Path(__file__).resolve().parent
#: Bump when the way a case is built changes, so that old caches are not used.
CACHE_FORMAT = 1
GROUPS = ("hips", "knees", "shoulders", "elbows")


# -- the shots -------------------------------------------------------------------

def case_specs(n_frames, width, height):
    """(name, synthetic_walker arguments) of the benchmark shots."""
    common = {"n_frames": n_frames, "width": width, "height": height}
    return [
        ("side-on", dict(common, direction_deg=0.0, motion="curves", seed=2)),
        ("diagonal 35°", dict(common, direction_deg=35.0, motion="mocap", seed=3,
                              bvh_path=default_mocap_path())),
    ]


def cache_key(kwargs) -> str:
    key = {k: v for k, v in kwargs.items() if k != "bvh_path"}
    if kwargs.get("bvh_path") is not None:
        # the file's content, not where it lies, decides the motion
        key["bvh_sha1"] = hashlib.sha1(Path(kwargs["bvh_path"]).read_bytes()).hexdigest()
    key["format"] = CACHE_FORMAT
    key["walkswap"] = walkswap.__version__
    return hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def build_case(kwargs):
    """Render the shot, build the plate and the mattes as tests/match/conftest.py does."""
    from walkswap.background import build_plate
    from walkswap.background.histogram import HistogramModeBackground
    from walkswap.matte import compute_matte
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(**kwargs)
    try:
        frames = [(f, img.astype(np.float16)) for f, img in shot.frames()]
    finally:
        shot.close()
    plate = build_plate(HistogramModeBackground(),
                        lambda: ((f, im.astype(np.float32)) for f, im in frames))
    mattes = np.stack([compute_matte(im.astype(np.float32), plate) for _f, im in frames])
    return {"frames": np.array(shot.frame_numbers), "mattes": mattes,
            "params": np.array(shot.params), "stance": tuple(shot.stance),
            "setup": shot.setup}


def load_case(kwargs, cache_dir: Path, *, rebuild=False):
    """The case from the cache, built and stored first where missing."""
    path = cache_dir / f"case-{cache_key(kwargs)}.npz"
    if path.exists() and not rebuild:
        with np.load(path, allow_pickle=False) as z:
            n, h, w = (int(v) for v in z["shape"])
            mattes = np.unpackbits(z["mattes"], count=n * h * w).reshape(n, h, w).astype(bool)
            setup = parse_camera_dict(json.loads(str(z["setup"])))
            return {"frames": z["frames"], "mattes": mattes, "params": z["params"],
                    "stance": tuple(str(s) for s in z["stance"]), "setup": setup,
                    "cache": path, "cached": True}
    t0 = time.perf_counter()
    case = build_case(kwargs)
    cache_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + f".tmp{os.getpid()}.npz")
    np.savez(tmp, frames=case["frames"], shape=np.array(case["mattes"].shape),
             mattes=np.packbits(case["mattes"], axis=None), params=case["params"],
             stance=np.array(case["stance"]), setup=json.dumps(case["setup"].to_dict()))
    os.replace(tmp, path)
    # the run must use exactly what a cached rerun would load
    case = load_case(kwargs, cache_dir)
    case["cached"] = False
    case["build_s"] = time.perf_counter() - t0
    return case


def write_matte_pngs(case, folder: Path) -> str:
    """The case's mattes as 8-bit single-channel PNG files; returns the pattern."""
    from walkswap.io import write_image

    pattern = folder / "matte.####.png"
    done = folder / "complete"
    if not done.exists():
        folder.mkdir(parents=True, exist_ok=True)
        for f, m in zip(case["frames"], case["mattes"]):
            write_image(folder / f"matte.{int(f):04d}.png", m, bit_depth=8)
        done.write_text("ok\n")
    return str(pattern)


def read_mattes(pattern: str, frames) -> np.ndarray:
    """Read a matte sequence back as ``walkswap track --matte`` does (bool (N, H, W))."""
    from walkswap.io import open_sequence

    seq = open_sequence(pattern, frames=[int(f) for f in frames])
    w, h = seq.resolution
    out = np.zeros((len(seq), h, w), dtype=bool)
    for i, f in enumerate(seq.frames):
        out[i] = seq.read_mask(f)
    return out


# -- the runs ----------------------------------------------------------------------

def matcher_runs(quick: bool):
    runs = [("stepwise", "stepwise", {}),
            ("global 8x120 (default)", "global", {}),
            ("global 16x250", "global", {"layers": 16, "particles": 250})]
    if not quick:
        runs.append(("global 20x800", "global", {"layers": 20, "particles": 800}))
        runs.append(("global 20x1600", "global", {"layers": 20, "particles": 1600}))
    return runs


def timed_fit(case, matcher, options, png_pattern):
    """One (read and) fit: the track, the fit time and the read time (s, or None)."""
    mattes = case["mattes"]
    read_s = None
    if png_pattern is not None:
        t0 = time.perf_counter()
        mattes = read_mattes(png_pattern, case["frames"])
        read_s = time.perf_counter() - t0
        if not np.array_equal(mattes, case["mattes"]):
            raise SystemExit("the mattes read back from the PNG files differ from those written")
    t0 = time.perf_counter()
    track = fit_track(mattes, case["frames"], case["setup"], matcher=matcher, options=options)
    return track, time.perf_counter() - t0, read_s


def run_one(case, matcher, options, png_pattern=None, *, repeat=3, repeat_below_s=20.0):
    track, fit_s, read_s = timed_fit(case, matcher, options, png_pattern)
    # Other jobs on a shared machine only ever slow a run down: short runs are
    # repeated and the fastest kept; the matchers are deterministic (fixed
    # seeds), so the track is the same each time.
    fits, reads = [fit_s], [read_s]
    while len(fits) < repeat and fit_s < repeat_below_s:
        _, f, r = timed_fit(case, matcher, options, png_pattern)
        fits.append(f)
        reads.append(r)
    fit_s = min(fits)
    read_fit_s = min(f + r for f, r in zip(fits, reads)) if read_s is not None else None
    n = len(case["frames"])
    s = score_motion(track.params, case["params"])
    return {
        "frames": n,
        "fitted": int(np.all(np.isfinite(track.params), axis=1).sum()),
        "evals": int(track.summary["evaluations"]),
        "evals_per_frame": track.summary["evaluations"] / n,
        "fit_s": fit_s,
        "runs": len(fits),
        "fps": n / fit_s,
        "read_fit_fps": n / read_fit_s if read_fit_s is not None else None,
        "rmse": s["rmse"],
        "switches": s["identity_switches"],
        "swapped": s["swapped"],
        "sliding_m": stance_sliding(track.joints3d["ankle_l"], track.joints3d["ankle_r"],
                                    track.stance),
        "iou": float(np.mean(track.scores)),
        "by_step": dict(track.summary.get("evaluations_by_step", {})),
    }


def reaches(glob, step) -> bool:
    """A global run is as accurate as stepwise: no RMSE group worse, no more switches."""
    return (all(glob["rmse"][g] <= step["rmse"][g] for g in (*GROUPS, "position"))
            and glob["switches"] <= step["switches"])


# -- reporting ------------------------------------------------------------------------

def machine():
    from _machine import machine as details  # benchmarks/ is on sys.path when run

    info = details()
    info["openblas_coretype"] = os.environ.get("OPENBLAS_CORETYPE")
    return info


def _row_cells(label, r):
    rm = r["rmse"]
    rf = f"{r['read_fit_fps']:.2f}" if r["read_fit_fps"] is not None else "–"
    return [label, f"{r['evals_per_frame']:.0f}", f"{r['fps']:.2f}", rf,
            *(f"{rm[g]:.1f}" for g in GROUPS), f"{100 * rm['position']:.1f}",
            str(r["switches"]), f"{100 * r['sliding_m']:.1f}", f"{r['iou']:.3f}",
            f"{r['fitted']}/{r['frames']}"]


HEADER = ["matcher", "evals/frame", "fit frames/s", "read+fit frames/s", "hips °", "knees °",
          "shoulders °", "elbows °", "position cm", "id switches", "sliding cm", "mean IoU",
          "fitted"]


def verdict(results):
    """Ratios against stepwise and the sentence on equal accuracy, for one shot."""
    step = results["stepwise"]
    ratios = []
    for label, r in results.items():
        if label == "stepwise":
            continue
        ratios.append((label, r["evals"] / step["evals"], step["fps"] / r["fps"],
                       reaches(r, step)))
    reached = [x for x in ratios if x[3]]
    if not reached:
        label, ev, _, _ = ratios[-1]
        text = (f"No global budget reaches stepwise accuracy (every RMSE group and the "
                f"identity switches no worse than stepwise's). At equal accuracy global "
                f"therefore needs **more than {ev:.1f}x** the evaluations of stepwise "
                f"(the ratio of its largest budget, {label.removeprefix('global ')}).")
    else:
        label, ev, _, _ = reached[0]
        text = (f"Global reaches stepwise accuracy (every RMSE group and the identity "
                f"switches no worse) at {label.removeprefix('global ')}: {ev:.1f}x the "
                f"evaluations of stepwise; at equal accuracy the ratio is at most that.")
    return ratios, text


def print_table(name, results):
    rows = [HEADER] + [_row_cells(label, r) for label, r in results.items()]
    widths = [max(len(row[k]) for row in rows) for k in range(len(HEADER))]
    print(f"\n{name}")
    for row in rows:
        print("  " + "  ".join(c.rjust(w) for c, w in zip(row, widths)))
    ratios, text = verdict(results)
    for label, ev, sp, ok in ratios:
        print(f"  {label}: {ev:.1f}x the evaluations of stepwise, stepwise {sp:.1f}x faster"
              f"{', reaches stepwise accuracy' if ok else ''}")
    print("  " + text.replace("**", ""))


def markdown(info, args, argv, shots, skipped):
    from _machine import machine_line, shown_command  # benchmarks/ is on sys.path when run

    threads = args.threads
    lines = [
        "## Tracking: stepwise vs global (benchmarks/bench_track.py)",
        "",
        machine_line(info)
        + (f", OPENBLAS_CORETYPE={info['openblas_coretype']}" if info["openblas_coretype"]
           else "") + f". `cv2.setNumThreads({threads})`; the matchers are single-threaded. "
        "The machine is shared with other jobs: fits shorter than 20 s are the fastest of "
        "3 runs, longer ones run once; compare ratios rather than absolute rates.",
        "",
        f"Command: `{shown_command('benchmarks/bench_track.py', argv)}`",
        "",
        f"Shots: synthetic walker, {args.frames} frames of {args.width}x{args.height}, "
        "mattes from the histogram-mode plate and `compute_matte` on the noisy frames "
        "(as in tests/match/conftest.py), not the true mattes. Accuracy against the true "
        "motion under the better global left/right labeling (`score_motion`); sliding = "
        "largest drift of a planted ankle within one stance (`stance_sliding`); mean IoU = "
        "mean of `track.scores`. Global budgets are layers x particles. fit frames/s = "
        "frames / time of one `fit_track`; read+fit (side-on only) adds reading the "
        "mattes back from 8-bit PNG files with `open_sequence` (page cache warm).",
        "",
    ]
    for name, results in shots.items():
        lines += [f"### {name}", "",
                  "| " + " | ".join(HEADER) + " |",
                  "|---|" + "---:|" * (len(HEADER) - 1)]
        for label, r in results.items():
            lines.append("| " + " | ".join(_row_cells(label, r)) + " |")
        ratios, text = verdict(results)
        step = results["stepwise"]
        by_step = ", ".join(f"{k} {v}" for k, v in step["by_step"].items())
        lines += ["", f"Stepwise: {step['evals']} evaluations in all, "
                      f"{step['evals_per_frame']:.0f} per frame"
                      + (f" (by step: {by_step}; the rest score the result)" if by_step else "")
                      + ". An evaluation is counted alike whatever it costs (stepwise's "
                      "position step scores the torso and head only; the matchers score "
                      "batches of different sizes and do other work between them), so "
                      "the frames/s ratio, not the evaluation ratio, is the cost ratio.", "",
                  "| global budget | evaluations / stepwise's | stepwise frames/s / global's "
                  "| reaches stepwise accuracy |", "|---|---:|---:|---|"]
        for label, ev, sp, ok in ratios:
            lines.append(f"| {label.removeprefix('global ')} | {ev:.1f}x | {sp:.1f}x | "
                         f"{'yes' if ok else 'no'} |")
        lines += ["", text, ""]
    for name, reason in skipped:
        lines += [f"### {name}", "", f"Skipped: {reason}", ""]
    return "\n".join(lines)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: 40 frames of 640x360, no 20x800 budget, print only")
    parser.add_argument("--out", "--output", dest="out", type=Path, default=None,
                        help="markdown file to write (default benchmarks/track_results.md; "
                             "with --quick nothing is written unless given)")
    parser.add_argument("--frames", type=int, default=None, help="frames per shot (100)")
    parser.add_argument("--width", type=int, default=None, help="image width (1280)")
    parser.add_argument("--height", type=int, default=None, help="image height (720)")
    parser.add_argument("--threads", type=int, default=1, help="cv2.setNumThreads")
    parser.add_argument("--cache-dir", type=Path,
                        default=Path(tempfile.gettempdir()) / "walkswap-bench-track",
                        help="where the rendered cases are cached (default: the temp dir)")
    parser.add_argument("--rebuild", action="store_true", help="ignore the cache")
    args = parser.parse_args(argv)
    quick_defaults = (40, 640, 360) if args.quick else (100, 1280, 720)
    args.frames = args.frames or quick_defaults[0]
    args.width = args.width or quick_defaults[1]
    args.height = args.height or quick_defaults[2]
    out = args.out if args.out is not None else (None if args.quick
                                                 else HERE / "track_results.md")
    cv2.setNumThreads(args.threads)
    info = machine()
    print(f"{info['cpu']}, {info['cores']} cores, {info['ram']}; cv2 threads {args.threads}; "
          f"{args.frames} frames of {args.width}x{args.height}")

    shots, skipped = {}, []
    for k, (name, kwargs) in enumerate(case_specs(args.frames, args.width, args.height)):
        bvh = kwargs.get("bvh_path")
        if bvh is not None and not Path(bvh).is_file():
            reason = (f"the motion-capture file is absent (expected "
                      f"../shared/realdata/mocap/{Path(bvh).name} beside the repository)")
            print(f"\n{name}: skipped, {reason}")
            skipped.append((name, reason))
            continue
        print(f"\n{name}: building or loading the shot ...", flush=True)
        case = load_case(kwargs, args.cache_dir, rebuild=args.rebuild)
        print(f"  {'built in %.0f s, ' % case['build_s'] if not case['cached'] else ''}"
              f"cached in {case['cache'].name}", flush=True)
        png = None
        if k == 0:
            png = write_matte_pngs(case, args.cache_dir / f"{case['cache'].stem}-png")
        results = {}
        for label, matcher, options in matcher_runs(args.quick):
            print(f"  {label} ...", end=" ", flush=True)
            r = run_one(case, matcher, options, png)
            results[label] = r
            print(f"{r['fit_s']:.1f} s (best of {r['runs']}), "
                  f"{r['evals_per_frame']:.0f} evals/frame", flush=True)
        shots[name] = results
        print_table(name, results)

    if out is not None:
        print()
        from _machine import write_results  # benchmarks/ is on sys.path when run

        write_results(out, markdown(info, args, argv, shots, skipped))
    return 0


if __name__ == "__main__":
    sys.exit(main())
