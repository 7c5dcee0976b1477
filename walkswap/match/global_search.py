"""The global baseline matcher: all nine parameters per frame, jointly.

This is the comparison the stepwise matcher must beat (docs/design.md §6): the
same silhouette energy, no walking constraints.  Each frame is searched by
layered annealing (Deutscher-style: a cloud of candidate poses around the
current best, shrinking layer by layer), started from the previous frame's
result; the first frame starts from a standing pose placed on the matte.
Without the walking constraints nothing ties the left leg to the left leg of
the previous frame once the legs cross, which is why it swaps them.
"""

from __future__ import annotations

import numpy as np

from walkswap.body.model import PARAM_NAMES, BodyModel
from walkswap.match.base import (API_VERSION, MatchProblem, MatchResult, frame_score,
                                 per_frame_result, processing_mattes, slide_onto_matte)
from walkswap.options import Option, validate_options

__all__ = ["GlobalMatcher"]

#: Initial spread of the candidate cloud per parameter (m / deg).
_SPREAD = np.array([0.12, 20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 25.0, 25.0])
_LOWER = np.array([-np.inf, -90.0, -90.0, 0.0, 0.0, -60.0, -60.0, 0.0, 0.0])
_UPPER = np.array([np.inf, 90.0, 90.0, 150.0, 150.0, 80.0, 80.0, 130.0, 130.0])

class GlobalMatcher:
    """Per-frame joint search of the nine parameters (baseline)."""

    name = "global"
    api_version = API_VERSION
    options = {
        "layers": Option(8, int, "annealing layers per frame", min=1, max=100),
        "particles": Option(120, int, "candidate poses per layer", min=4, max=100000),
        "shrink": Option(0.6, float, "spread factor from one layer to the next",
                         min=0.05, max=1.0),
        "target_height_px": Option(110, int, "walker height in processing pixels",
                                   min=40, max=600),
        "seed": Option(0, int, "random seed"),
        "min_area_frac": Option(0.25, float, "matte area below this fraction of the "
                                "median is 'no person'", min=0.0, max=1.0),
    }

    def __init__(self, **options):
        self.config = validate_options(self.options, options, plugin=self.name)

    def fit(self, problem: MatchProblem, *, progress=None) -> MatchResult:
        cfg = self.config
        rng = np.random.default_rng(cfg["seed"])
        setup = problem.setup
        body = BodyModel(setup.height_m)
        n = len(problem.frames)
        raster, small, empty = processing_mattes(problem,
                                                 target_height_px=cfg["target_height_px"],
                                                 min_area_frac=cfg["min_area_frac"])
        params = np.full((n, 9), np.nan)
        scores = np.zeros(n)
        reasons = [None] * n
        prev = None
        for i in range(n):
            if empty[i]:
                reasons[i] = "no person"
                prev = None
                if progress is not None:
                    progress(i + 1, n)
                continue
            if prev is not None:
                start = prev
            else:
                start = np.zeros(9)
                start[0] = slide_onto_matte(raster, small[i])
            best, best_e = start, self._energy(raster, start[None], small[i])[0]
            spread = _SPREAD.copy()
            for _layer in range(cfg["layers"]):
                cand = best + rng.normal(size=(cfg["particles"], 9)) * spread
                cand = np.clip(cand, _LOWER, _UPPER)
                e = self._energy(raster, cand, small[i])
                j = int(np.argmax(e))
                if e[j] > best_e:
                    best, best_e = cand[j], e[j]
                spread = spread * cfg["shrink"]
            params[i] = best
            scores[i] = frame_score(raster, best, small[i])
            prev = best
            if progress is not None:
                progress(i + 1, n)
        return per_frame_result(params, scores, reasons, body=body, raster=raster)

    @staticmethod
    def _energy(raster, cand, matte):
        counts = raster.score(cand, matte)
        a, s, m = counts[:, 0], counts[:, 1], counts[:, 2]
        return (4 * a - s - m).astype(float)


assert len(PARAM_NAMES) == 9
