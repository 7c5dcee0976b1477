"""Silhouette evaluations per second of :class:`SilhouetteRasterizer.score`.

A 1280×720 shot (the sample camera), a walker on a diagonal line, K random
candidate poses around a walking pose scored against that pose's matte, at
160×90, 320×180 and 640×360 processing sizes.  One core, best of a few
repeats, process CPU time.  Run: ``python benchmarks/bench_raster.py
[--candidates K]``.

Per size and part set, in the same run:

* ``compiled``: ``score`` as walkswap runs it (outlines in numpy, the counting
  in the compiled loop of ``walkswap.body._raster_jit``);
* ``numpy``: the same with the compiled loop switched off (the fallback
  where numba is missing; the counts are the same);
* ``opencv``: the obvious alternative, and walkswap's method before the
  compiled loop: each outline filled with ``cv2.fillConvexPoly`` into one
  reused buffer, the buffer counted inside the silhouette's box with
  ``cv2.countNonZero`` (against the matte too) and cleared, in a Python loop
  over the candidates;
* ``outlines``: the outline polygons alone (``SilhouetteRasterizer.polygons``),
  the part every method shares.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from walkswap.body import BodyModel, SilhouetteRasterizer
from walkswap.body import raster as raster_mod
from walkswap.camera import Camera, WalkLine

_SHIFT = 8


def _opencv_score(ras, params, matte, parts):
    """Counts by filling the outlines with OpenCV (the alternative measured)."""
    h, w = ras.shape
    polys, valid, _names = ras.polygons(params, parts=parts)
    flat = polys.reshape(len(polys), -1, 2)
    lo = np.floor(flat.min(axis=1)).astype(int) - 2
    hi = np.ceil(flat.max(axis=1)).astype(int) + 3
    fixed = np.rint(np.clip(polys, -1e5, 1e5) * (1 << _SHIFT)).astype(np.int32)
    buf = np.zeros((h, w), np.uint8)
    m8 = matte.view(np.uint8)
    out = np.zeros((len(params), 3), np.int64)
    out[:, 1] = cv2.countNonZero(m8)
    for i in range(len(params)):
        if not valid[i]:
            continue
        for poly in fixed[i]:
            cv2.fillConvexPoly(buf, poly, 1, cv2.LINE_8, _SHIFT)
        x0, y0 = max(lo[i, 0], 0), max(lo[i, 1], 0)
        x1, y1 = min(hi[i, 0], w), min(hi[i, 1], h)
        if x1 <= x0 or y1 <= y0:
            continue
        roi = buf[y0:y1, x0:x1]
        out[i, 2] = cv2.countNonZero(roi)
        out[i, 0] = cv2.countNonZero(roi & m8[y0:y1, x0:x1])
        roi.fill(0)
    return out


def bench(width: int, k: int, repeats: int, parts=None) -> dict:
    cam = Camera(1280, 720, 1100.0, [640.0, 360.0], [0.0, 1.4, 6.0], [0.0, 0.9, 0.0])
    walk = WalkLine([-3.0, 0.0, -0.5], [1.0, 0.0, 0.3])
    body = BodyModel(1.75)
    ras = SilhouetteRasterizer(cam, body, walk, target_width=width)
    rng = np.random.default_rng(0)
    truth = np.array([3.0, 20, -20, 30, 10, 25, -15, 5, 40])
    matte = ras.downscale_matte(
        SilhouetteRasterizer(cam, body, walk, scale=1.0).render(truth).astype(bool))
    params = np.tile(truth, (k, 1))
    params[:, 0] += rng.normal(0, 0.1, k)
    params[:, 1:] += rng.normal(0, 10, (k, 8))
    params[:, [3, 4, 7, 8]] = np.abs(params[:, [3, 4, 7, 8]])
    saved = raster_mod._load_jit
    numpy_path = lambda: None  # noqa: E731

    def compiled(p):
        return ras.score(p, matte, parts=parts)

    def fallback(p):
        raster_mod._load_jit = numpy_path
        try:
            return ras.score(p, matte, parts=parts)
        finally:
            raster_mod._load_jit = saved

    methods = {"compiled": compiled, "numpy": fallback,
               "opencv": lambda p: _opencv_score(ras, p, matte, parts),
               "outlines": lambda p: ras.polygons(p, parts=parts)}
    rates = {}
    for name, fn in methods.items():
        n = k if name != "numpy" else max(k // 10, 100)   # the fallback is slow
        fn(params[:100])                                  # warm-up (and compile)
        best = np.inf
        for _ in range(repeats):
            t = time.process_time()
            fn(params[:n])
            best = min(best, time.process_time() - t)
        rates[name] = n / best
    same = np.array_equal(compiled(params[:500]), fallback(params[:500]))
    rates["equal"] = same
    return rates


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    print("evaluations per second of CPU time (one thread); compiled/opencv = speed-up "
          "over OpenCV's fill")
    print(f"{'size':>9}  {'parts':>12}  {'compiled':>9}  {'numpy':>7}  {'opencv':>7}  "
          f"{'outlines':>8}  {'compiled/opencv':>15}  same counts")
    for width in (160, 320, 640):
        size = f"{width}x{width * 9 // 16}"
        for parts, label in ((None, "all"), (("torso", "head"), "torso+head")):
            r = bench(width, args.candidates, args.repeats, parts)
            print(f"{size:>9}  {label:>12}  {r['compiled']:9.0f}  {r['numpy']:7.0f}  "
                  f"{r['opencv']:7.0f}  {r['outlines']:8.0f}  "
                  f"{r['compiled'] / r['opencv']:14.2f}x  {'yes' if r['equal'] else 'NO'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
