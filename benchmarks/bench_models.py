"""Benchmark every background model and every matcher on one synthetic shot.

Run from the repository root::

    .venv/bin/python benchmarks/bench_models.py            # full run, writes models_results.md
    .venv/bin/python benchmarks/bench_models.py --quick    # smoke run, prints only

What is measured
----------------
One synthetic shot with ground truth (:func:`walkswap.testing.synthetic_walker`,
side-on, analytic gait curves, ``seed=2``: the side-on shot of
``bench_track.py``), 100 frames of 1280x720 by default, is rendered once
(untimed) and kept in memory as float32 frames; everything below runs on the
same frames in the same process.

Background models (``histogram-mode``, ``median``, and ``mog2``, ``knn``,
``gsoc``, ``cnt``, ``lsbp`` from the ``walkswap-opencv`` plugin), each
loaded through the plugin registry (:func:`walkswap.plugins.load_plugin`)
and built with its default options, as ``walkswap plate --model NAME`` does:

* plate frames/s: frames of the shot / the time of one
  :func:`walkswap.background.build_plate` (every pass of a multi-pass model
  is charged);
* plate PSNR against the true, noise-free background, ``10 log10(1 / MSE)``
  over every pixel and channel (as ``bench_plate.py``), and over the pixels
  the walker covered in at least one frame (the union of the true mattes),
  where a model has to recover the background from the frames without him,
  and over the pixels he covers in the first frame, where a model that
  keeps what it learned first leaves a ghost of him;
* matte F-measure against the true mattes: the matte is walkswap's own stage,
  :func:`walkswap.matte.compute_matte` with default options on every noisy
  frame against that model's plate, as ``walkswap matte`` does; precision,
  recall and F are pooled over all pixels of the shot.  The subtractor models
  also give their own masks (``foreground(frame)``, the plugin's protocol):
  after the plate, every frame is run through ``foreground`` again in shot
  order (as the plugin's README says to) and those raw masks are scored the
  same way, in a separate column, with their own frames/s.

Matchers (``stepwise``, ``global``, and ``annealing`` from the
``walkswap-annealing`` plugin), each loaded through the registry by
:func:`walkswap.match.track.fit_track` with default options, on the same
noisy mattes: those of the histogram-mode plate above (not the true
mattes), with the shot's true camera set-up:

* RMSE of hips, knees, shoulders, elbows (degrees) and position (cm) against
  the true motion under the better global left/right labeling, and identity
  switches (:func:`walkswap.testing.scoring.score_motion`);
* mean IoU (mean of ``track.scores``) and frames fitted;
* silhouette evaluations per frame (``track.summary["evaluations"]``, the
  matcher's own count) and fit frames/s (the time of one ``fit_track``).

Timing: one thread throughout -- ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``,
``MKL_NUM_THREADS`` are 1 before numpy loads, ``cv2.setNumThreads(1)``, and the
models' ``threads`` option is 1 by default.  Every model first runs on a few
frames untimed (lazy imports, allocator).  A measurement shorter than
``--repeat-below`` seconds (20) is repeated (``--repeat`` runs, 3) and the
fastest kept, because other jobs on a shared machine only ever make a run
slower; the models and matchers are deterministic, so only the time differs.
"""

from __future__ import annotations

import os

# One thread for the numeric libraries: they read this when they load.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from walkswap.background import build_plate  # noqa: E402
from walkswap.match.track import fit_track  # noqa: E402
from walkswap.matte import compute_matte  # noqa: E402
from walkswap.plugins import list_plugins, load_plugin  # noqa: E402
from walkswap.testing import synthetic_walker  # noqa: E402
from walkswap.testing.scoring import score_motion  # noqa: E402

HERE = Path(__file__).resolve().parent
MODELS = ("histogram-mode", "median", "mog2", "knn", "gsoc", "cnt", "lsbp")
MATCHERS = ("stepwise", "global", "annealing")
GROUPS = ("hips", "knees", "shoulders", "elbows")
WARMUP_FRAMES = 4


# -- the shot ----------------------------------------------------------------------

def render_shot(n_frames, width, height):
    """The frames (float32), true plate, true mattes and truth of the benchmark shot."""
    shot = synthetic_walker(n_frames=n_frames, width=width, height=height,
                            direction_deg=0.0, motion="curves", seed=2)
    try:
        numbers, frames = [], []
        for f, img in shot.frames():
            numbers.append(f)
            frames.append(np.ascontiguousarray(img, dtype=np.float32))
        true_mattes = np.stack([shot.true_matte(f) for f in numbers])
    finally:
        shot.close()
    return {"numbers": np.array(numbers), "frames": frames, "plate": shot.plate,
            "true_mattes": true_mattes, "params": np.array(shot.params), "setup": shot.setup}


def shot_stream(shot, count=None):
    """``frames()`` for build_plate: (frame number, frame) of the first ``count`` frames."""
    n = len(shot["frames"]) if count is None else count
    return lambda: zip(shot["numbers"][:n].tolist(), shot["frames"][:n])


# -- measuring ---------------------------------------------------------------------

def timed(fn, *, repeat, repeat_below_s):
    """``fn()``'s result and its fastest time (s) over the runs, and the run count."""
    t0 = time.perf_counter()
    result = fn()
    times = [time.perf_counter() - t0]
    while len(times) < repeat and times[0] < repeat_below_s:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return result, min(times), len(times)


def psnr_db(estimate, truth, mask=None):
    """``10 log10(1 / MSE)`` over every channel of the pixels in ``mask`` (all if None)."""
    err = estimate.astype(np.float64) - truth.astype(np.float64)
    if mask is not None:
        err = err[mask]
    mse = float(np.mean(err ** 2))
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def f_measure(masks, truth):
    """Precision, recall and F pooled over every pixel of the shot."""
    tp = fp = fn = 0
    for m, t in zip(masks, truth):
        tp += int(np.count_nonzero(m & t))
        fp += int(np.count_nonzero(m & ~t))
        fn += int(np.count_nonzero(~m & t))
    precision = tp / (tp + fp) if tp + fp else 0.0
    recall = tp / (tp + fn) if tp + fn else 0.0
    f = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"precision": precision, "recall": recall, "f": f}


def distribution(kind, name):
    for info in list_plugins(kind):
        if info.name == name:
            return info.distribution
    return None


def run_model(name, shot, crossed, args):
    first = shot["true_mattes"][0]
    cls = load_plugin("background", name)       # as run_plate: the registry, default options
    build_plate(cls(), shot_stream(shot, WARMUP_FRAMES))

    def plate_run():
        model = cls()
        return model, build_plate(model, shot_stream(shot))

    (model, plate), plate_s, runs = timed(plate_run, repeat=args.repeat,
                                          repeat_below_s=args.repeat_below)
    n = len(shot["frames"])
    mattes = np.stack([compute_matte(f, plate) for f in shot["frames"]])
    out = {"plugin": distribution("background", name), "passes": int(getattr(model, "passes", 1)),
           "plate_fps": n / plate_s, "plate_s": plate_s, "runs": runs,
           "psnr_all": psnr_db(plate, shot["plate"]),
           "psnr_crossed": psnr_db(plate, shot["plate"], crossed),
           # a model that keeps what it learned first keeps the walker of frame 1
           "psnr_first": psnr_db(plate, shot["plate"], first),
           "psnr_rest": psnr_db(plate, shot["plate"], crossed & ~first),
           "matte": f_measure(mattes, shot["true_mattes"]), "mattes": mattes,
           "native": None}
    fp = mattes & ~shot["true_mattes"]
    out["fp_in_first"] = (float(np.count_nonzero(fp[:, first]) / np.count_nonzero(fp))
                          if fp.any() else 0.0)
    if callable(getattr(model, "foreground", None)):
        # A second pass in shot order over the model that has seen the whole
        # shot (that of the first timed run), as the plugin's README says.
        t0 = time.perf_counter()
        masks = [model.foreground(f) for f in shot["frames"]]
        out["native_fps"] = n / (time.perf_counter() - t0)
        out["native"] = f_measure(masks, shot["true_mattes"])
    return out


def run_matcher(name, mattes, shot, args):
    n = len(shot["numbers"])
    fit_track(mattes[:2], shot["numbers"][:2], shot["setup"], matcher=name)   # warm-up

    def fit():
        return fit_track(mattes, shot["numbers"], shot["setup"], matcher=name)

    track, fit_s, runs = timed(fit, repeat=args.repeat, repeat_below_s=args.repeat_below)
    s = score_motion(track.params, shot["params"])
    return {"plugin": distribution("matcher", name), "fps": n / fit_s, "fit_s": fit_s,
            "runs": runs, "frames": n,
            "fitted": int(np.all(np.isfinite(track.params), axis=1).sum()),
            "evals_per_frame": track.summary["evaluations"] / n,
            "rmse": s["rmse"], "switches": s["identity_switches"],
            "iou": float(np.mean(track.scores))}


# -- reporting ----------------------------------------------------------------------

MODEL_HEADER = ["model", "plugin", "passes", "plate frames/s", "PSNR all dB",
                "PSNR crossed dB", "PSNR frame-1 walker dB", "matte P", "matte R", "matte F",
                "own mask F", "own mask frames/s"]
MATCHER_HEADER = ["matcher", "plugin", "evals/frame", "fit frames/s", "hips °", "knees °",
                  "shoulders °", "elbows °", "position cm", "id switches", "mean IoU",
                  "fitted"]


def model_cells(name, r):
    m, nat = r["matte"], r["native"]
    return [name, r["plugin"] or "?", str(r["passes"]), f"{r['plate_fps']:.1f}",
            f"{r['psnr_all']:.1f}", f"{r['psnr_crossed']:.1f}", f"{r['psnr_first']:.1f}",
            f"{m['precision']:.3f}",
            f"{m['recall']:.3f}", f"{m['f']:.3f}",
            f"{nat['f']:.3f}" if nat else "–",
            f"{r['native_fps']:.1f}" if nat else "–"]


def matcher_cells(name, r):
    rm = r["rmse"]
    return [name, r["plugin"] or "?", f"{r['evals_per_frame']:.0f}", f"{r['fps']:.2f}",
            *(f"{rm[g]:.1f}" for g in GROUPS), f"{100 * rm['position']:.1f}",
            str(r["switches"]), f"{r['iou']:.3f}", f"{r['fitted']}/{r['frames']}"]


def print_table(header, rows):
    rows = [header] + rows
    widths = [max(len(row[k]) for row in rows) for k in range(len(header))]
    for row in rows:
        print("  " + "  ".join(c.rjust(w) for c, w in zip(row, widths)))


def md_table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|---|---|" + "---:|" * (len(header) - 2)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return lines


def _names(keys):
    return ", ".join(f"`{k}`" for k in keys)


def comments(models, matchers, n_frames):
    """Short observations, every one computed from the numbers of this run."""
    out = []
    if models:
        by_psnr = sorted(models, key=lambda k: -models[k]["psnr_crossed"])
        best, fastest = by_psnr[0], max(models, key=lambda k: models[k]["plate_fps"])
        text = (f"Plate: `{best}` recovers the crossed pixels best "
                f"({models[best]['psnr_crossed']:.1f} dB), the fastest plate is `{fastest}` "
                f"({models[fastest]['plate_fps']:.1f} frames/s)")
        if "histogram-mode" in models and "mog2" in models:
            h, m = models["histogram-mode"], models["mog2"]
            text += (f"; histogram-mode runs at {h['plate_fps'] / m['plate_fps']:.1f}x the "
                     "rate of the `mog2` plugin, whose time includes converting every float "
                     "frame to 8-bit sRGB BGR (bench_plate.py times raw MOG2 on frames "
                     "converted beforehand)")
        out.append(text + ".")
        # A ghost: the plate is much worse where the walker stood in frame 1
        # than over the rest of the pixels he crossed.
        ghosts = [k for k, r in models.items() if r["psnr_first"] < r["psnr_rest"] - 10.0]
        if ghosts:
            out.append(
                f"{_names(ghosts)} keep the walker of the first frames in their plate: over "
                "the pixels he covers in frame 1 their PSNR is "
                + ", ".join(f"{models[k]['psnr_first']:.1f}" for k in ghosts)
                + " dB against "
                + ", ".join(f"{models[k]['psnr_rest']:.1f}" for k in ghosts)
                + f" dB over the other crossed pixels: in {n_frames} frames, with default "
                "options, they have not replaced what they learned first (see the "
                "walkswap-opencv README on how slowly each one learns).")
        worst = min(models, key=lambda k: models[k]["matte"]["f"])
        top = max(models, key=lambda k: models[k]["matte"]["f"])
        w = models[worst]
        out.append(f"Matte: walkswap's matte is best from the `{top}` plate (F "
                   f"{models[top]['matte']['f']:.3f}) and worst from `{worst}`'s (F "
                   f"{w['matte']['f']:.3f}, {100 * w['fp_in_first']:.0f}% of its false "
                   "foreground lies where the walker stood in frame 1).")
        natives = {k: r for k, r in models.items() if r["native"]}
        if natives:
            better = [k for k, r in natives.items() if r["native"]["f"] > r["matte"]["f"]]
            out.append("The subtractors' own masks (raw `foreground`, no clean-up) score F "
                       + ", ".join(f"{r['native']['f']:.3f} (`{k}`)" for k, r in natives.items())
                       + "; " + (f"only {_names(better)}'s beat walkswap's matte from the "
                                 "same plate." if better else
                                 "none beats walkswap's matte from the same plate."))
    if matchers and "stepwise" in matchers:
        step = matchers["stepwise"]
        others = [k for k in matchers if k != "stepwise"]
        if others:
            out.append("Matchers: " + "; ".join(
                f"`{k}` uses {matchers[k]['evals_per_frame'] / step['evals_per_frame']:.1f}x "
                f"stepwise's evaluations and {step['fps'] / matchers[k]['fps']:.1f}x its time, "
                f"with knees {matchers[k]['rmse']['knees']:.1f}° (stepwise "
                f"{step['rmse']['knees']:.1f}°), elbows {matchers[k]['rmse']['elbows']:.1f}° "
                f"({step['rmse']['elbows']:.1f}°), {matchers[k]['switches']} identity "
                f"switches ({step['switches']})" for k in others) + ".")
    return out


def markdown(info, args, argv, models, matchers, notes, total_s):
    from _machine import machine_line, shown_command  # benchmarks/ is on sys.path when run

    lines = [
        "## Background models and matchers, one run (benchmarks/bench_models.py)",
        "",
        machine_line(info) + ". "
        "One thread: OMP/OpenBLAS/MKL threads 1, `cv2.setNumThreads(1)`, the models' "
        "`threads` option at its default 1. The machine is shared with other jobs: "
        + (f"measurements shorter than {args.repeat_below:.0f} s are the fastest of "
           f"{args.repeat} runs, longer ones run once" if args.repeat > 1 else
           "every measurement runs once")
        + f"; compare ratios rather than absolute rates. Whole run: {total_s / 60:.1f} min.",
        "",
        f"Command: `{shown_command('benchmarks/bench_models.py', argv)}`",
        "",
        f"Shot: `synthetic_walker(n_frames={args.frames}, width={args.width}, "
        f"height={args.height}, direction_deg=0, motion=\"curves\", seed=2)` (the side-on "
        "shot of bench_track.py), rendered once; every model and matcher runs on the same "
        "frames. Every plugin is loaded through the registry (`walkswap.plugins`) with its "
        "default options, as the CLI does.",
        "",
        "### Background models",
        "",
        "plate frames/s = frames / time of one `build_plate` (all passes). PSNR = "
        "10 log10(1/MSE) against the true noise-free background, over the whole frame and "
        "over the pixels the walker covered in at least one frame (union of the true "
        "mattes, "
        f"{notes['crossed_frac']:.1%} of the frame) and over the pixels he covers in the "
        "first frame (where a model that keeps what it learned first shows a ghost). "
        "Matte P/R/F: walkswap's matte stage "
        "(`compute_matte`, default options, as `walkswap matte`) on every noisy frame "
        "against that model's plate, scored against the true mattes, pooled over all "
        "pixels of the shot. Own mask: the subtractor plugins' `foreground(frame)` masks "
        "(OpenCV's own, shadows as background, no clean-up), taken in a second pass over "
        "the shot after the plate was built, scored the same way; its frames/s is that "
        "pass alone.",
        "",
        *md_table(MODEL_HEADER, [model_cells(k, r) for k, r in models.items()]),
        "",
    ]
    if matchers:
        lines += [
            "### Matchers",
            "",
            "On the histogram-mode plate's mattes above (`compute_matte`, not the true "
            "mattes), with the shot's true camera set-up. RMSE against the true motion "
            "under the better global left/right labeling and identity switches from "
            "`score_motion`; mean IoU = mean of `track.scores`; evals/frame = "
            "`track.summary[\"evaluations\"]` / frames (silhouette evaluations, each "
            "matcher's own count; stepwise's position step scores the torso and head "
            "only, so an evaluation is not the same cost everywhere); fit frames/s = "
            "frames / time of one `fit_track`. "
            + (notes["matcher_range"] or "Every matcher fits the whole shot."),
            "",
            *md_table(MATCHER_HEADER, [matcher_cells(k, r) for k, r in matchers.items()]),
            "",
        ]
    lines += ["### Comments", "", *(f"- {c}" for c in comments(models, matchers, args.frames)), ""]
    return "\n".join(lines)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: 30 frames of 640x360, one run each, print only")
    parser.add_argument("--frames", type=int, default=None, help="frames of the shot (100)")
    parser.add_argument("--width", type=int, default=None, help="image width (1280)")
    parser.add_argument("--height", type=int, default=None, help="image height (720)")
    parser.add_argument("--models", default=",".join(MODELS),
                        help="background models, comma-separated (default: all seven)")
    parser.add_argument("--matchers", default=",".join(MATCHERS),
                        help="matchers, comma-separated (default: all three; '' for none)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="runs of a short measurement, the fastest kept (3)")
    parser.add_argument("--repeat-below", type=float, default=20.0,
                        help="repeat only measurements shorter than this (s, 20)")
    parser.add_argument("--out", "--output", dest="out", type=Path, default=None,
                        help="markdown file (default benchmarks/models_results.md; with "
                             "--quick nothing is written unless given)")
    args = parser.parse_args(argv)
    q = args.quick
    args.frames = args.frames or (30 if q else 100)
    args.width = args.width or (640 if q else 1280)
    args.height = args.height or (360 if q else 720)
    if q:
        args.repeat = 1
    models_wanted = [m for m in args.models.split(",") if m]
    matchers_wanted = [m for m in args.matchers.split(",") if m]
    out = args.out if args.out is not None else (None if q else HERE / "models_results.md")
    cv2.setNumThreads(1)
    from _machine import machine  # benchmarks/ is on sys.path when run

    info = machine()
    t_start = time.perf_counter()
    print(f"{info['cpu']}, {info['cores']} cores, {info['ram']}; one thread; "
          f"{args.frames} frames of {args.width}x{args.height}", flush=True)

    t0 = time.perf_counter()
    shot = render_shot(args.frames, args.width, args.height)
    crossed = shot["true_mattes"].any(axis=0)
    print(f"rendered the shot in {time.perf_counter() - t0:.0f} s; the walker covers "
          f"{crossed.mean():.1%} of the frame over the shot", flush=True)

    models = {}
    for name in models_wanted:
        print(f"  plate {name} ...", end=" ", flush=True)
        t0 = time.perf_counter()
        models[name] = run_model(name, shot, crossed, args)
        r = models[name]
        print(f"{r['plate_fps']:.1f} frames/s (best of {r['runs']}), "
              f"PSNR {r['psnr_all']:.1f} / {r['psnr_crossed']:.1f} dB, "
              f"matte F {r['matte']['f']:.3f}"
              + (f", own mask F {r['native']['f']:.3f}" if r["native"] else "")
              + f"; {time.perf_counter() - t0:.0f} s in all", flush=True)
    print("\nbackground models")
    print_table(MODEL_HEADER, [model_cells(k, r) for k, r in models.items()])

    matchers = {}
    if matchers_wanted:
        if "histogram-mode" in models:
            mattes = models["histogram-mode"]["mattes"]
        else:
            plate = build_plate(load_plugin("background", "histogram-mode")(),
                                shot_stream(shot))
            mattes = np.stack([compute_matte(f, plate) for f in shot["frames"]])
        for name in matchers_wanted:
            print(f"  fit {name} ...", end=" ", flush=True)
            r = matchers[name] = run_matcher(name, mattes, shot, args)
            print(f"{r['fit_s']:.1f} s (best of {r['runs']}), "
                  f"{r['evals_per_frame']:.0f} evals/frame", flush=True)
        print("\nmatchers (histogram-mode mattes)")
        print_table(MATCHER_HEADER, [matcher_cells(k, r) for k, r in matchers.items()])
    total_s = time.perf_counter() - t_start
    print(f"\nwhole run {total_s:.0f} s")
    for line in comments(models, matchers, args.frames):
        print("- " + line.replace("`", ""))
    if out is not None:
        notes = {"crossed_frac": float(crossed.mean()), "matcher_range": None}
        from _machine import write_results  # benchmarks/ is on sys.path when run

        write_results(out, markdown(info, args, argv, models, matchers, notes, total_s))
    return 0


if __name__ == "__main__":
    sys.exit(main())
