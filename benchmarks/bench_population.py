"""Benchmark the matchers over a population of walkers that are not the body model.

Run from the repository root::

    .venv/bin/python benchmarks/bench_population.py            # 24 shots, writes population_results.md
    .venv/bin/python benchmarks/bench_population.py --quick    # 6 small shots, prints only

What is measured
----------------
* ``--shots`` population shots (:mod:`walkswap.testing.population`, seed
  ``--seed``): each walker has its own skeleton (not walkswap.body's
  fractions), girth, clothing and hair; analytic or motion-capture gait with
  out-of-plane motion (hip abduction and rotation, pelvis yaw and list, arm
  swing turned inward); cameras side-on to 45° at 640x360 to 1280x720; a
  pillar in some shots; true or stage (histogram plate + difference) mattes;
  the camera given or estimated from the mattes
  (:func:`walkswap.camera.complete_setup`).  Motion-capture shots need the
  CMU take in ``../shared``; where it is absent only the analytic curves are
  drawn (said in the output).
* Every matcher (``--matchers``, through the plugin registry:
  ``walkswap.match.track.fit_track``) fits the same mattes with its default
  options.  Scored against the truth measured on the walker's own skeleton
  (:func:`walkswap.testing.scoring.score_motion`): RMSE per joint group under
  the better global left/right labeling, ``inf`` where any frame is
  unfitted; identity switches; position RMSE (camera-given shots only: an
  estimated camera has its own metric frame); planted-foot slide = the
  largest horizontal drift of the *fitted* ankle over each *true* stance
  interval (:func:`~walkswap.testing.scoring.stance_sliding` on the fitted
  ankles with the true stance legs, in the better labeling); frames fitted.
* The frozen-mean baseline: each true angle frozen at its mean over the shot
  (:func:`walkswap.testing.population.frozen_mean_rmse`), per group, and
  each matcher's RMSE as a ratio of it, per shot.
* With ``--mediapipe-python``: MediaPipe Pose as the peer on the first
  ``--peer-shots`` shots (rendered again to PNG frames, run out of process
  by ``_mediapipe_pose.py`` in its own environment), against stepwise on the
  same frames: 3D knee and elbow flexion from MediaPipe's world landmarks and
  from stepwise's parameters, both against the true skeleton's 3D flexion.
* Distributions over the shots: median, 90th percentile (linear
  interpolation) and worst.  Results of each fitted shot are kept in a
  JSON-lines file in the temp directory (keyed by the population, the
  walkswap version and a digest of walkswap's source, :func:`code_digest`),
  so an interrupted run resumes where it stopped and a run of other code
  does not take up these results.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402

import walkswap  # noqa: E402
from walkswap.testing import default_mocap_path  # noqa: E402
from walkswap.testing.population import (  # noqa: E402
    frozen_mean_rmse, population_shot, population_specs)
from walkswap.testing.scoring import score_motion, stance_sliding  # noqa: E402

HERE = Path(__file__).resolve().parent
GROUPS = ("hips", "knees", "shoulders", "elbows")
#: Bump when the way a shot is built or scored changes, so old results are not reused.
RESULTS_FORMAT = 1
#: The issue's population targets (docs/matching.md).
TARGETS = {"hips": (3.0, 5.0), "knees": (3.0, 5.0), "shoulders": (5.0, 8.0),
           "elbows": (5.0, 8.0)}


def code_digest() -> str:
    """A digest of walkswap's source (the package and the bundled plugins).

    A cached shot result is only as good as the code that fitted it: two
    runs of different code (an A/B in two checkouts, or the same checkout
    before and after a change) share the walkswap version, so the cache is
    keyed by this digest too, and each row carries it.
    """
    pkg = Path(walkswap.__file__).resolve().parent
    h = hashlib.sha1()
    for root in (pkg, pkg.parent / "plugins"):
        for path in sorted(root.rglob("*.py")) if root.is_dir() else ():
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(b"\0")
            h.update(path.read_bytes())
    return h.hexdigest()[:12]


def load_cached_rows(cache: Path, code: str, n: int, matchers) -> list:
    """The cache's rows fitted by this ``code`` for the shots and matchers asked for.

    One row per (shot, matcher), the last written winning: several runs may
    have appended to one file.  Rows of other code are left out and counted
    in one printed line.
    """
    latest, other = {}, 0
    for line in cache.read_text().splitlines():
        if not line.strip():
            continue
        r = json.loads(line)
        if r.get("code") != code:
            other += 1
            continue
        if r["index"] < n and r["matcher"] in matchers:
            latest[(r["index"], r["matcher"])] = r
    if other:
        print(f"{cache}: {other} cached result(s) of other walkswap code left out")
    return list(latest.values())


def true_stance_slide(track, shot, swapped: bool) -> float:
    """Largest drift of the fitted ankle over the true stance intervals (m)."""
    al, ar = track.joints3d["ankle_l"], track.joints3d["ankle_r"]
    if swapped:
        al, ar = ar, al
    return stance_sliding(al, ar, shot.stance)


def fit_and_score(shot, matcher: str, mattes, setup) -> dict:
    from walkswap.match.track import fit_track

    t0 = time.perf_counter()
    track = fit_track(mattes, shot.frame_numbers, setup, matcher=matcher)
    fit_s = time.perf_counter() - t0
    s = score_motion(track.params, shot.params)
    n = len(shot.frame_numbers)
    return {"matcher": matcher, "fit_s": fit_s, "fps": n / fit_s,
            "rmse": s["rmse"], "rmse_fitted": s["rmse_fitted"],
            "switches": s["identity_switches"], "fitted": s["frames"], "frames": n,
            "position_m": s["rmse"]["position"] if shot.camera_given else None,
            "slide_m": true_stance_slide(track, shot, s["swapped"])}


def run_shot(spec, matchers, bvh) -> list:
    """Render one shot, fit it with every matcher: one result dict per matcher."""
    t0 = time.perf_counter()
    shot = population_shot(spec, bvh_path=bvh)
    try:
        mattes = shot.input_mattes()
        build_s = time.perf_counter() - t0
        base = {"index": spec.index, "source": spec.source, "clothing": spec.clothing,
                "hair": spec.hair, "height_m": spec.skeleton.height_m,
                "girth": spec.skeleton.girth, "cadence": spec.cadence_spm,
                "elbow_mean": spec.elbow_mean_deg, "size": f"{spec.width}x{spec.height}",
                "direction": spec.direction_deg, "reverse": spec.reverse,
                "cam_h": spec.camera_height_m, "occluded": shot.occluded_share,
                "matte": spec.matte, "camera_given": spec.camera_given,
                "mirrored": spec.mirrored, "frozen": frozen_mean_rmse(shot.params),
                "build_s": build_s}
        try:
            setup, notes = shot.matcher_setup(mattes)
            setup_error = None
        except Exception as exc:  # an estimation failure is a result, not a crash
            setup, setup_error = None, f"{type(exc).__name__}: {exc}"
        out = []
        for m in matchers:
            if setup is None:
                r = {"matcher": m, "error": f"camera estimation: {setup_error}"}
            else:
                try:
                    r = fit_and_score(shot, m, mattes, setup)
                except Exception as exc:
                    r = {"matcher": m, "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
                    traceback.print_exc()
            out.append({**base, **r})
        return out
    finally:
        shot.close()


# -- MediaPipe Pose as the peer ----------------------------------------------------

#: MediaPipe Pose landmark indices (the person's own left and right)
MP = {"hip_l": 23, "hip_r": 24, "knee_l": 25, "knee_r": 26, "ankle_l": 27, "ankle_r": 28,
      "shoulder_l": 11, "shoulder_r": 12, "elbow_l": 13, "elbow_r": 14, "wrist_l": 15,
      "wrist_r": 16}


def flexion_3d(a, b, c):
    """Flexion (deg) at joint b of the chain a-b-c: 0 straight, from 3D points (N, 3)."""
    u, v = a - b, c - b
    cos = np.sum(u * v, axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
    return 180.0 - np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def true_flexions(joints) -> dict:
    """3D knee and elbow flexion of the true skeleton: {name: (N,)}."""
    out = {}
    for s in "lr":
        out[f"knee_{s}"] = flexion_3d(joints[f"hip_{s}"], joints[f"knee_{s}"],
                                      joints[f"ankle_{s}"])
        out[f"elbow_{s}"] = flexion_3d(joints[f"shoulder_{s}"], joints[f"elbow_{s}"],
                                       joints[f"wrist_{s}"])
    return out


def flexion_rmse(est: dict, true: dict) -> dict:
    """Knee and elbow RMSE under the better global left/right labeling; NaN frames = inf."""
    best = None
    for swap in (False, True):
        err = {}
        for g in ("knee", "elbow"):
            d = []
            for s, o in (("l", "r"), ("r", "l")):
                e = est[f"{g}_{o if swap else s}"]
                d.append(e - true[f"{g}_{s}"])
            d = np.concatenate(d)
            err[g + "s"] = (float(np.sqrt(np.mean(d ** 2))) if np.all(np.isfinite(d))
                            else math.inf)
        if best is None or sum(err.values()) < sum(best.values()):
            best = err
    return best


def run_peer(spec, mp_python: Path, bvh, workdir: Path) -> dict:
    """MediaPipe Pose and stepwise on the same frames: 3D knee and elbow flexion RMSE."""
    import subprocess

    from walkswap.io.images import write_image
    from walkswap.match.track import fit_track

    shot = population_shot(spec, bvh_path=bvh)
    try:
        folder = workdir / f"shot{spec.index:02d}"
        folder.mkdir(parents=True, exist_ok=True)
        for k, (_f, img) in enumerate(shot.shot.frames(), start=1):
            write_image(folder / f"{k:04d}.png", img)
        out = folder / "mediapipe.json"
        subprocess.run([str(mp_python), str(HERE / "_mediapipe_pose.py"),
                        str(folder / "%04d.png"), str(out)], check=True,
                       stderr=subprocess.DEVNULL)
        got = json.loads(out.read_text())
        n = len(shot.frame_numbers)
        world = np.full((n, 33, 3), np.nan)
        for key, lms in got["world"].items():
            world[int(key) - 1] = np.asarray(lms, float)[:, :3]
        P = {k: world[:, i] for k, i in MP.items()}
        mp_flex = true_flexions(P)
        truth = true_flexions(shot.joints3d)
        mattes = shot.input_mattes()
        setup, _ = shot.matcher_setup(mattes)
        track = fit_track(mattes, shot.frame_numbers, setup, matcher="stepwise")
        ws = {"knee_l": track.params[:, 7], "knee_r": track.params[:, 8],
              "elbow_l": track.params[:, 3], "elbow_r": track.params[:, 4]}
        return {"index": spec.index, "mediapipe": flexion_rmse(mp_flex, truth),
                "stepwise": flexion_rmse(ws, truth),
                "mp_frames": int(np.all(np.isfinite(world[:, :, 0]), axis=1).sum()),
                "frames": n, "camera_given": spec.camera_given}
    finally:
        shot.close()


def peer_lines(peers):
    lines = ["### MediaPipe Pose as the peer", "",
             "The first shots again, rendered to PNG frames: MediaPipe Pose "
             "(`mediapipe==0.10.5`, bundled full model, video mode, in its own virtual "
             "environment through `benchmarks/_mediapipe_pose.py`) and stepwise on the same "
             "frames. 3D knee and elbow flexion (0 = straight) from MediaPipe's world "
             "landmarks and from stepwise's parameters (its model is planar, so its "
             "flexion parameter is its 3D flexion), both against the 3D flexion of the "
             "true skeleton, under the better left/right labeling; a frame without a "
             "person counts as `inf`.", "",
             "| shot | camera | MediaPipe knees ° | stepwise knees ° | ratio | "
             "MediaPipe elbows ° | stepwise elbows ° | ratio | MediaPipe frames |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for p in peers:
        m, w = p["mediapipe"], p["stepwise"]
        rk = w["knees"] / m["knees"] if math.isfinite(m["knees"]) else math.nan
        re_ = w["elbows"] / m["elbows"] if math.isfinite(m["elbows"]) else math.nan
        lines.append(f"| {p['index']} | {'given' if p['camera_given'] else 'estimated'} | "
                     f"{_fmt(m['knees'])} | {_fmt(w['knees'])} | {_fmt(rk, digits=2)} | "
                     f"{_fmt(m['elbows'])} | {_fmt(w['elbows'])} | {_fmt(re_, digits=2)} | "
                     f"{p['mp_frames']}/{p['frames']} |")
    return lines


# -- statistics ------------------------------------------------------------------

def _stats(values):
    v = np.array([np.inf if x is None else x for x in values], float)
    if len(v) == 0:
        return (math.nan, math.nan, math.nan)
    finite = np.where(np.isnan(v), np.inf, v)
    srt = np.sort(finite)

    def pct(q):
        pos = q * (len(srt) - 1)
        lo, hi = int(math.floor(pos)), int(math.ceil(pos))
        if not np.isfinite(srt[hi]):
            return math.inf
        return float(srt[lo] + (srt[hi] - srt[lo]) * (pos - lo))

    return pct(0.5), pct(0.9), float(srt[-1])


def _fmt(x, scale=1.0, digits=1):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    if math.isinf(x):
        return "inf"
    return f"{x * scale:.{digits}f}"


def summarise(rows, matchers):
    """Per matcher: the distributions (median, p90, worst) of every measure."""
    out = {}
    for m in matchers:
        rs = [r for r in rows if r["matcher"] == m]
        ok = [r for r in rs if "error" not in r]
        d = {"shots": len(rs), "errors": len(rs) - len(ok)}
        for g in GROUPS:
            # a failed shot counts as an infinite error in every group
            d[g] = _stats([r["rmse"][g] for r in ok] + [math.inf] * d["errors"])
            d[g + "_ratio"] = _stats([r["rmse"][g] / r["frozen"][g] for r in ok]
                                     + [math.inf] * d["errors"])
        d["position"] = _stats([r["position_m"] for r in ok if r["position_m"] is not None])
        d["slide"] = _stats([r["slide_m"] for r in ok] + [math.inf] * d["errors"])
        d["switches_total"] = sum(r["switches"] for r in ok)
        d["shots_with_switches"] = sum(r["switches"] > 0 for r in ok)
        d["fitted"] = sum(r["fitted"] for r in ok)
        d["frames"] = sum(r["frames"] for r in ok)
        d["fully_fitted"] = sum(r["fitted"] == r["frames"] for r in ok)
        d["fps"] = _stats([r["fps"] for r in ok])
        out[m] = d
    first = next(iter(rows), None)
    if first is not None:
        seen = {}
        for r in rows:
            seen.setdefault(r["index"], r["frozen"])
        out["frozen-mean baseline"] = {g: _stats([f[g] for f in seen.values()])
                                       for g in GROUPS}
    return out


def table_lines(summary, matchers):
    head = ["measure"] + list(matchers)
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * len(matchers)]

    def row(label, cells):
        lines.append("| " + " | ".join([label] + cells) + " |")

    def trip(t, scale=1.0, digits=1):
        return " / ".join(_fmt(x, scale, digits) for x in t)

    for g in GROUPS:
        row(f"{g} RMSE ° (median / p90 / worst)", [trip(summary[m][g]) for m in matchers])
    for g in GROUPS:
        row(f"{g} ÷ frozen-mean (median / p90 / worst)",
            [trip(summary[m][g + "_ratio"], digits=2) for m in matchers])
    row("identity switches (total; shots with any)",
        [f"{summary[m]['switches_total']}; {summary[m]['shots_with_switches']}"
         for m in matchers])
    row("planted-foot slide cm (median / p90 / worst)",
        [trip(summary[m]["slide"], 100.0) for m in matchers])
    row("position RMSE cm, camera given (median / p90 / worst)",
        [trip(summary[m]["position"], 100.0) for m in matchers])
    row("frames fitted (shots fully fitted)",
        [f"{summary[m]['fitted']}/{summary[m]['frames']} ({summary[m]['fully_fitted']}"
         f"/{summary[m]['shots'] - summary[m]['errors']})" for m in matchers])
    row("shots failed (no track)", [str(summary[m]["errors"]) for m in matchers])
    row("fit frames/s (median)", [_fmt(summary[m]["fps"][0], digits=1) for m in matchers])
    base = summary.get("frozen-mean baseline")
    if base:
        lines += ["", "Frozen-mean baseline (each true angle frozen at its mean over the "
                  "shot), RMSE ° median / p90 / worst: "
                  + "; ".join(f"{g} {trip(base[g])}" for g in GROUPS) + "."]
    return lines


def shot_lines(rows, matchers):
    """One row per shot: its spec and each matcher's leg/arm RMSE and switches."""
    head = ["shot", "motion", "walker", "camera", "matte", "frozen legs/arms °"]
    head += [f"{m} hips/knees/shoulders/elbows °, switches" for m in matchers]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    by_shot = {}
    for r in rows:
        by_shot.setdefault(r["index"], {})[r["matcher"]] = r
    for idx in sorted(by_shot):
        rs = by_shot[idx]
        r0 = next(iter(rs.values()))
        fz = r0["frozen"]
        mirrored = " mirrored" if r0["source"] == "mocap" and r0["mirrored"] else ""
        cells = [str(idx),
                 f"{r0['source']}{mirrored}, {r0['cadence']:.0f} spm, "
                 f"elbow {r0['elbow_mean']:.0f}°",
                 f"{r0['height_m']:.2f} m, girth {r0['girth']:.2f}, {r0['clothing']}, "
                 f"{r0['hair']} hair",
                 f"{r0['size']}, {r0['direction']:.0f}°{' R→L' if r0['reverse'] else ''}, "
                 f"{r0['cam_h']:.1f} m, {'given' if r0['camera_given'] else 'estimated'}"
                 + (f", pillar {100 * r0['occluded']:.0f} %" if r0["occluded"] else ""),
                 r0["matte"],
                 f"{max(fz['hips'], fz['knees']):.1f}/{max(fz['shoulders'], fz['elbows']):.1f}"]
        for m in matchers:
            r = rs.get(m)
            if r is None:
                cells.append("–")
            elif "error" in r:
                cells.append("failed: " + r["error"][:60].replace("|", "/"))
            else:
                cells.append("/".join(_fmt(r["rmse"][g]) for g in GROUPS)
                             + f", {r['switches']}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def markdown(info, argv, args, summary, rows, matchers, note):
    from _machine import machine_line, shown_command  # benchmarks/ is on sys.path when run

    lines = [
        "## Population accuracy (benchmarks/bench_population.py)",
        "",
        machine_line(info) + ". "
        "Shared with other jobs: the frames/s are indicative only.",
        "",
        f"Command: `{shown_command('benchmarks/bench_population.py', argv)}`",
        "",
        f"Shots: {len({r['index'] for r in rows})} population shots of seed {args.seed} "
        f"({args.frames} frames at 25 fps each; {note}). Every matcher with its default "
        "options. RMSE against the nine angles measured on the walker's own skeleton, under "
        "the better global left/right labeling; `inf` where a frame was not fitted or the "
        "shot failed. Slide = largest drift of the fitted ankle over a true stance. "
        "Position only where the camera was given.",
        "",
    ]
    lines += table_lines(summary, matchers)
    t = ", ".join(f"{g} median ≤ {a:g}°, p90 ≤ {b:g}°" for g, (a, b) in TARGETS.items())
    lines += ["", f"Issue targets: {t}; 0 identity switches; slide ≤ 0.5 cm; position ≤ 2 cm; "
              "every group ≤ 0.5× the frozen-mean baseline.", "", "### Per shot", ""]
    lines += shot_lines(rows, matchers)
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="6 small shots (640x360-800x450, 32 frames), print only")
    ap.add_argument("--shots", type=int, default=None, help="number of shots (default 24)")
    ap.add_argument("--frames", type=int, default=None,
                    help="frames per shot (default 48; 32 with --quick)")
    ap.add_argument("--seed", type=int, default=0, help="population seed")
    ap.add_argument("--matchers", default="stepwise,global,annealing",
                    help="comma-separated registered matcher names")
    ap.add_argument("--bvh", default=None, help="CMU walk BVH (default ../shared/realdata)")
    ap.add_argument("--out", default=None,
                    help="results file (default benchmarks/population_results.md; "
                         "none with --quick)")
    ap.add_argument("--cache", default=None,
                    help="JSON-lines results cache (default in the temp directory)")
    ap.add_argument("--rerun", action="store_true", help="ignore cached shot results")
    ap.add_argument("--mediapipe-python", type=Path, default=None, metavar="PYTHON",
                    help="python of a virtual environment with mediapipe==0.10.5: also run "
                         "MediaPipe Pose as the peer on the first --peer-shots shots")
    ap.add_argument("--peer-shots", type=int, default=6, help="shots for the peer (default 6)")
    ap.add_argument("--part", default=None, metavar="K/M",
                    help="fit only the shots whose index is K modulo M (to run M processes "
                         "side by side on one cache each; a last run without --part "
                         "and with every cache concatenated writes the report)")
    args = ap.parse_args(argv)
    n = args.shots if args.shots is not None else (6 if args.quick else 24)
    args.frames = args.frames if args.frames is not None else (32 if args.quick else 48)
    matchers = [m.strip() for m in args.matchers.split(",") if m.strip()]
    bvh = Path(args.bvh) if args.bvh else default_mocap_path()
    sources = ("curves", "mocap") if bvh.is_file() else ("curves",)
    note = ("analytic and motion-capture gait" if len(sources) == 2 else
            "analytic gait only: the CMU take is absent")
    print(f"population seed {args.seed}: {n} shots, {args.frames} frames; {note}")
    specs = population_specs(n, seed=args.seed, quick=args.quick, sources=sources,
                             n_frames=args.frames)
    key = f"pop-s{args.seed}-n{args.frames}-{'q' if args.quick else 'f'}-{len(sources)}"
    code = code_digest()
    cache = Path(args.cache) if args.cache else (
        Path(tempfile.gettempdir()) / "walkswap-bench-population"
        / f"{key}-v{walkswap.__version__}-c{code}-f{RESULTS_FORMAT}.jsonl")
    cache.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    if cache.exists() and not args.rerun:
        rows = load_cached_rows(cache, code, n, matchers)
    done = {(r["index"], r["matcher"]) for r in rows}
    part = None
    if args.part:
        k, m_ = (int(x) for x in args.part.split("/"))
        part = (k, m_)
    for spec in specs:
        if part is not None and spec.index % part[1] != part[0]:
            continue
        todo = [m for m in matchers if (spec.index, m) not in done]
        if not todo:
            continue
        t0 = time.perf_counter()
        got = [{**r, "code": code} for r in run_shot(spec, todo, bvh)]
        with cache.open("a") as fh:
            for r in got:
                fh.write(json.dumps(r) + "\n")
        rows += got
        parts = []
        for r in got:
            if "error" in r:
                parts.append(f"{r['matcher']} failed ({r['error'][:70]})")
            else:
                parts.append(f"{r['matcher']} " + "/".join(_fmt(r["rmse"][g]) for g in GROUPS)
                             + f" sw {r['switches']} fit {r['fitted']}/{r['frames']}")
        print(f"shot {spec.index:2d} ({time.perf_counter() - t0:.0f} s): " + "; ".join(parts),
              flush=True)
    rows.sort(key=lambda r: (r["index"], matchers.index(r["matcher"])))
    summary = summarise(rows, matchers)
    print()
    print("\n".join(table_lines(summary, matchers)))
    peers = []
    if args.mediapipe_python is not None and part is None:
        with tempfile.TemporaryDirectory(prefix="walkswap-peer-") as tmp:
            for spec in specs[:args.peer_shots]:
                peers.append(run_peer(spec, args.mediapipe_python, bvh, Path(tmp)))
                p = peers[-1]
                print(f"peer shot {spec.index}: MediaPipe knees {_fmt(p['mediapipe']['knees'])} "
                      f"elbows {_fmt(p['mediapipe']['elbows'])}; stepwise knees "
                      f"{_fmt(p['stepwise']['knees'])} elbows {_fmt(p['stepwise']['elbows'])}",
                      flush=True)
        print("\n".join(peer_lines(peers)))
    if (args.quick and args.out is None) or part is not None:
        return 0
    sys.path.insert(0, str(HERE))
    from _machine import machine, write_results

    out = Path(args.out) if args.out else HERE / "population_results.md"
    text = markdown(machine(), sys.argv[1:] if argv is None else argv, args, summary, rows,
                    matchers, note)
    if peers:
        text += "\n" + "\n".join(peer_lines(peers)) + "\n"
    write_results(out, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
