"""The stepwise matcher on a few population shots, scored against their truth.

What is asserted is what the matcher achieves today on walkers that are not
its body model (docs/matching.md, "Accuracy over a population of walkers"):
every frame fitted, no identity switch, hips below 0.8x and knees below the
error of freezing each angle at its mean (measured today: hips 0.63-0.71x,
knees 0.69-0.87x on these three shots).  The issue's population targets (hips and
knees median <= 3 deg, shoulders and elbows <= 5 deg over >= 12 shots) are
not met yet and are measured by benchmarks/bench_population.py instead.
"""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.match.track import fit_track
from walkswap.testing.population import frozen_mean_rmse, population_shot, population_specs
from walkswap.testing.scoring import score_motion


@pytest.mark.slow
@pytest.mark.parametrize("index", [0, 1, 2])
def test_stepwise_on_population_shots(index):
    # quick shots (640x360 or 800x450, 32 frames), analytic gait: the take is
    # not needed; seed 11 draws an estimated camera and stage mattes among them
    spec = population_specs(3, seed=11, quick=True, sources=("curves",))[index]
    with population_shot(spec) as shot:
        mattes = shot.input_mattes()
        setup, _ = shot.matcher_setup(mattes)
        track = fit_track(mattes, shot.frame_numbers, setup, matcher="stepwise")
        s = score_motion(track.params, shot.params)
        base = frozen_mean_rmse(shot.params)
    assert s["unfitted"] == 0
    assert s["identity_switches"] == 0
    assert s["rmse"]["hips"] < 0.8 * base["hips"], (s["rmse"], base)
    assert s["rmse"]["knees"] < base["knees"], (s["rmse"], base)
    assert np.isfinite(s["rmse"]["elbows"])
