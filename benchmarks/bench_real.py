"""walkswap's 2D joints on real clips against an independent reference, MediaPipe Pose.

    .venv/bin/python benchmarks/bench_real.py              # both real clips, writes benchmarks/real_results.md
    .venv/bin/python benchmarks/bench_real.py --no-write   # prints only

For every clip in ``../shared/realdata`` (``walking/walking.avi``,
``outdoor/two_walkers.mp4``) it

1. runs ``walkswap track CLIP -o DIR/tracks.json`` as a user would (the
   command's own defaults: plate, matte, camera estimate, stepwise matcher),
   timing the command's wall clock;
2. runs MediaPipe Pose (``mediapipe==0.10.5``, whose wheel bundles the full
   pose-landmark model, so it runs offline) on the same decoded frames, in a
   virtual environment of its own (``benchmarks/.venv-mediapipe``, created on
   first use: MediaPipe needs ``numpy<2``, walkswap does not);
3. compares the twelve limb joints both know (shoulders, elbows, wrists, hips,
   knees, ankles) in every frame where MediaPipe sees a person, with the best
   left/right labelling per frame (MediaPipe and walkswap may disagree about
   which side is which in a side view; the benchmark scores the placement,
   not the labels) and, where the tracks folder holds several tracks (one per
   walker), the track nearest to MediaPipe's person in that frame.

Distances are in body heights: MediaPipe's vertical span from the eyes to the
lowest foot point in that frame divided by 0.936 (eye height over stature,
Winter's anthropometric fractions), so the figure does not depend on the
clip's resolution or on walkswap's own height estimate.

Reported per clip: frames where MediaPipe sees a person, the share of them
that walkswap fitted, the share of walkswap's joints within 0.05 and 0.1 body
heights of MediaPipe's (over the frames walkswap fitted, and counting an
unfitted frame's joints as misses), and the median distance.  MediaPipe is a
reference, not the truth: on a clean side view its own joints scatter by a
few hundredths of a body height.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine, machine_line, shown_command, write_results  # noqa: E402

_HERE = Path(__file__).resolve().parent
_REPO = _HERE.parent
_SHARED = _REPO.parent / "shared" / "realdata"
CLIPS = {"walking.avi": _SHARED / "walking" / "walking.avi",
         "two_walkers.mp4": _SHARED / "outdoor" / "two_walkers.mp4"}

# walkswap joint -> MediaPipe Pose landmark index
JOINTS = {"shoulder_l": 11, "shoulder_r": 12, "elbow_l": 13, "elbow_r": 14,
          "wrist_l": 15, "wrist_r": 16, "hip_l": 23, "hip_r": 24,
          "knee_l": 25, "knee_r": 26, "ankle_l": 27, "ankle_r": 28}
_EYES = (2, 5)
_FEET = (27, 28, 29, 30, 31, 32)
EYE_FRACTION = 0.936
MEDIAPIPE = "mediapipe==0.10.5"


def mediapipe_python(venv: Path) -> Path:
    """The Python of MediaPipe's own virtual environment, created on first use."""
    python = venv / "bin" / "python"
    if python.exists():
        return python
    print(f"creating {venv.relative_to(_REPO)} with {MEDIAPIPE} (first run only)", flush=True)
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", MEDIAPIPE, "numpy<2"], check=True)
    return python


def run_mediapipe(python: Path, clip: Path, out: Path) -> dict:
    subprocess.run([str(python), str(_HERE / "_mediapipe_pose.py"), str(clip), str(out)],
                   check=True, stderr=subprocess.DEVNULL)
    with open(out) as fh:
        return json.load(fh)


def run_walkswap(clip: Path, folder: Path) -> float:
    walkswap = Path(sys.executable).parent / "walkswap"
    start = time.perf_counter()
    proc = subprocess.run([str(walkswap), "-q", "track", str(clip), "-o", str(folder / "tracks.json")],
                          capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        print(f"  walkswap track failed ({proc.returncode}): {proc.stderr.strip()}", flush=True)
    return wall


def load_tracks(folder: Path) -> list[dict]:
    """Every tracks file in the folder as {frame: (12, 2) joints}."""
    tracks = []
    for path in sorted(glob.glob(str(folder / "*.json"))):
        with open(path) as fh:
            data = json.load(fh)
        if data.get("schema") != "walkswap.tracks":
            continue
        for walker in data.get("walkers", [data]):
            joints = {}
            for fr in walker["frames"]:
                j2 = fr.get("joints2d") or {}
                if not fr.get("fitted", True) or any(j2.get(n) is None for n in JOINTS):
                    continue
                joints[int(fr["frame"])] = np.array([j2[n] for n in JOINTS], dtype=float)
            tracks.append(joints)
    return tracks


def _swap(points: np.ndarray) -> np.ndarray:
    """The same joints with left and right exchanged (pairs are adjacent in JOINTS)."""
    return points.reshape(-1, 2, 2)[:, ::-1].reshape(-1, 2)


def compare(mp: dict, tracks: list[dict]) -> dict:
    names = list(JOINTS)
    distances, seen, fitted = [], 0, 0
    for key, landmarks in mp["frames"].items():
        frame = int(key)
        lm = np.asarray(landmarks, dtype=float)
        span = lm[list(_FEET), 1].max() - lm[list(_EYES), 1].min()
        if span <= 0:
            continue
        body_h = span / EYE_FRACTION
        ref = lm[[JOINTS[n] for n in names], :2]
        seen += 1
        best = None
        for track in tracks:
            ours = track.get(frame)
            if ours is None:
                continue
            for labelled in (ours, _swap(ours)):
                d = np.linalg.norm(labelled - ref, axis=1) / body_h
                if best is None or np.mean(d) < np.mean(best):
                    best = d
        if best is None:
            distances.append(np.full(len(names), np.inf))
        else:
            fitted += 1
            distances.append(best)
    d = np.array(distances) if distances else np.zeros((0, len(names)))
    ok = np.isfinite(d).all(axis=1)
    fin = d[ok]
    return {"seen": seen, "fitted": fitted,
            "within05": float(np.mean(fin < 0.05)) if fin.size else float("nan"),
            "within10": float(np.mean(fin < 0.10)) if fin.size else float("nan"),
            "within10_all": float(np.mean(d < 0.10)) if d.size else float("nan"),
            "median": float(np.median(fin)) if fin.size else float("nan")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--venv", type=Path, default=_HERE / ".venv-mediapipe",
                    help="MediaPipe's virtual environment (created if missing)")
    ap.add_argument("--output", type=Path, default=_HERE / "real_results.md")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args(argv)

    missing = [n for n, p in CLIPS.items() if not p.exists()]
    if missing:
        print(f"bench_real: the real clips are not here ({', '.join(missing)}): "
              "they live in ../shared/realdata beside the repository", file=sys.stderr)
        return 2
    python = mediapipe_python(args.venv)
    rows = []
    with tempfile.TemporaryDirectory(prefix="walkswap-bench-real-") as tmp:
        for name, clip in CLIPS.items():
            folder = Path(tmp) / name
            folder.mkdir()
            print(f"{name}: walkswap track ...", flush=True)
            wall = run_walkswap(clip, folder)
            print(f"{name}: MediaPipe Pose ...", flush=True)
            mp = run_mediapipe(python, clip, Path(tmp) / f"{name}.mediapipe.json")
            result = compare(mp, load_tracks(folder))
            result.update(clip=name, wall=wall)
            rows.append(result)
            print(f"  {result}", flush=True)

    m = machine()
    lines = ["## Real clips against MediaPipe Pose: `bench_real.py`", "",
             f"Command: `{shown_command('benchmarks/bench_real.py', argv or sys.argv[1:])}`. "
             + machine_line(m) + f"; reference {MEDIAPIPE} (full landmark model) in its own "
             "venv.", "",
             "| clip | frames with a person (MediaPipe) | fitted by walkswap | "
             "joints within 0.05 H | within 0.1 H | within 0.1 H, unfitted as misses | "
             "median distance (H) | `walkswap track` wall |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['clip']} | {r['seen']} | {r['fitted']} ({r['fitted'] / max(r['seen'], 1):.0%}) | "
                     f"{r['within05']:.0%} | {r['within10']:.0%} | {r['within10_all']:.0%} | "
                     f"{r['median']:.3f} | {r['wall']:.1f} s |")
    lines += ["", "H: body height, from MediaPipe's eye-to-foot span / 0.936 in each frame. "
              "Best left/right labelling per frame; the nearest walkswap track per frame "
              "where there are several walkers. Goal (issue 12): >= 90% within 0.1 H on both clips.", ""]
    text = "\n".join(lines)
    print(text)
    if not args.no_write:
        write_results(args.output, text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
