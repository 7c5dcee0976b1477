"""Silhouette evaluations per second of :class:`SilhouetteRasterizer.score`.

A 1280×720 shot (the sample camera), a walker on a diagonal line, K random
candidate poses around a walking pose scored against that pose's matte, at
160×90, 320×180 and 640×360 processing sizes.  One core, best of a few
repeats.  Run: ``python benchmarks/bench_raster.py [--candidates K]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from walkswap.body import BodyModel, SilhouetteRasterizer
from walkswap.camera import Camera, WalkLine


def bench(width: int, k: int, repeats: int, parts=None) -> float:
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
    ras.score(params[:100], matte, parts=parts)        # warm-up
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        ras.score(params, matte, parts=parts)
        best = min(best, time.perf_counter() - t)
    return k / best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"{'size':>9}  {'parts':>12}  {'evals/s':>9}")
    for width in (160, 320, 640):
        size = f"{width}x{width * 9 // 16}"
        for parts, label in ((None, "all"), (("torso", "head"), "torso+head")):
            rate = bench(width, args.candidates, args.repeats, parts)
            print(f"{size:>9}  {label:>12}  {rate:9.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
