"""The stepwise matcher over a population of walkers, scored against their truth.

Twelve quick shots (640x360 or 800x450, 32 frames) of the seeded
population (:mod:`walkswap.testing.population`): walkers that are not the
matcher's body model, analytic and motion-capture gait (the tests skip
where the CMU take in ../shared is absent: its shots are part of the
population), cameras given or estimated from the mattes, true or stage
mattes, a pillar in some.  Asserted over the shots, per joint group:
the median and the 90th percentile of the RMSE, and each shot's RMSE
against the predictor that freezes every angle at its true mean; and the
fitted trunk lean (step 2a) against the true one.

The issue's population targets (hips and knees median <= 3 deg and p90 <=
5 deg, shoulders and elbows median <= 5 deg and p90 <= 8 deg) are not all
met yet: the limits below are what the matcher reaches today with a small
margin, a regression guard, and docs/matching.md ("Accuracy over a
population of walkers") names the gap.
"""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.match.track import fit_track
from walkswap.testing.population import frozen_mean_rmse, population_shot, population_specs
from walkswap.testing.scoring import GROUPS, score_motion

N_SHOTS = 12

#: (median, p90) RMSE limits per group (degrees): what stepwise reaches today
#: on these twelve shots with a margin (measured, docs/matching.md: hips
#: 4.1 / 7.2, knees 7.9 / 12.6, shoulders 9.0 / 19.1, elbows 11.3 / 24.2
#: since the silhouettes are counted by pixel centre instead of filled by
#: OpenCV; 4.9 / 8.2, 7.3 / 12.6, 8.0 / 13.9, 10.6 / 21.0 before).  The p90 of
#: twelve shots is the second-worst shot, and the arms' swing with the
#: smallest change: the old rasterizer with its outlines shrunk by 0.45 px
#: instead of 0.5 moved the shoulders by 1.5 deg per shot on average (up to
#: 4.5) and the elbows by 2.8 (up to 7.4).  So these limits catch a gross
#: regression, not a degree.  The issue's targets (hips and knees 3 / 5,
#: shoulders and elbows 5 / 8) are not met yet.
LIMITS = {"hips": (6.0, 9.5), "knees": (9.5, 14.5), "shoulders": (10.5, 21.5),
          "elbows": (14.0, 27.0)}


@pytest.fixture(scope="module")
def population_results(shared):
    # The population and its limits include the motion-capture shots: without
    # the take the seed draws other shots, which these limits were not measured on.
    bvh = shared("realdata", "mocap", "cmu_02_01_walk.bvh")
    out = []
    for spec in population_specs(N_SHOTS, seed=0, quick=True, sources=("curves", "mocap")):
        with population_shot(spec, bvh_path=bvh) as shot:
            mattes = shot.input_mattes()
            setup, _ = shot.matcher_setup(mattes)
            track = fit_track(mattes, shot.frame_numbers, setup, matcher="stepwise")
            out.append((spec, score_motion(track.params, shot.params),
                        frozen_mean_rmse(shot.params)))
            leans.append((spec, float(track.body.get("lean_deg", 0.0)), _true_lean(shot)))
    return out


#: (spec, fitted trunk lean, true trunk lean) per shot, filled by the fixture
leans = []


def _true_lean(shot) -> float:
    """Mean lean of the true trunk (deg, forward +): shoulder midpoint against
    the hip joints' midpoint in the plane of the walking direction and up."""
    j = shot.joints3d
    f = np.asarray(shot.setup.walk.forward, float)
    v = 0.5 * (j["shoulder_l"] + j["shoulder_r"]) - 0.5 * (j["hip_l"] + j["hip_r"])
    return float(np.degrees(np.arctan2(v @ f, v[:, 1])).mean())


def _pct(values, q):
    return float(np.percentile(np.asarray(values, float), q))


@pytest.mark.slow
def test_every_frame_fitted_without_identity_switches(population_results):
    # measured: one switch, behind a pillar (shot 8); pelvis within 4.1 cm
    # where the camera is given (an estimated camera has its own scale)
    for spec, s, _base in population_results:
        assert s["unfitted"] == 0, (spec.index, s)
        assert s["identity_switches"] <= (1 if spec.occluder else 0), (spec.index, s)
        if spec.camera_given:
            assert s["rmse"]["position"] <= 0.05, (spec.index, s["rmse"])


@pytest.mark.slow
@pytest.mark.parametrize("group", list(GROUPS))
def test_population_median_and_p90(population_results, group):
    rmse = [s["rmse"][group] for _spec, s, _b in population_results]
    med, p90 = _pct(rmse, 50), _pct(rmse, 90)
    lim_med, lim_p90 = LIMITS[group]
    assert med <= lim_med, (group, med, sorted(rmse))
    assert p90 <= lim_p90, (group, p90, sorted(rmse))


@pytest.mark.slow
def test_fitted_trunk_lean_follows_the_true_one(population_results):
    # Step 2a: the analytic walkers lean forward, the motion-capture subject
    # back.  Measured: |fitted - true| median 2.4 deg, worst 7.6 deg (shot 5,
    # camera estimated at 33 deg: no lean found, true -7.6); never the wrong
    # side where the true lean is 2 deg or more.
    errors = [abs(fit - true) for _spec, fit, true in leans]
    assert _pct(errors, 50) <= 3.0, leans
    for spec, fit, true in leans:
        if abs(true) >= 2.0:
            assert fit * true >= 0.0, (spec.index, fit, true)


@pytest.mark.slow
def test_legs_beat_the_frozen_mean_by_about_half(population_results):
    # Hips and knees against freezing each angle at its true mean: measured
    # hips at most 0.68x on every shot without a pillar (shot 10; median
    # 0.29x over all shots), knees at most 0.75x (median 0.40x); behind a
    # pillar they do not (shot 8: 1.19x, 1.63x after an identity switch).
    # With OpenCV's fill: hips at most 0.57x (the same shot 10; 0.67x with
    # the outlines shrunk by 0.45 px instead of 0.5), knees 0.66x.
    clear = [(s, b) for spec, s, b in population_results if not spec.occluder]
    for group, shot_limit, median_limit in (("hips", 0.75, 0.4), ("knees", 0.8, 0.55)):
        ratios = [s["rmse"][group] / b[group] for s, b in clear]
        assert max(ratios) <= shot_limit, (group, sorted(ratios))
        every = [s["rmse"][group] / b[group] for _spec, s, b in population_results]
        assert _pct(every, 50) <= median_limit, (group, sorted(every))


@pytest.mark.slow
def test_arms_against_the_frozen_mean(population_results):
    # Shoulders beat freezing on the median shot (measured 0.73x), not by
    # half; the elbows do not beat it yet (median 1.37x, 1.16x with OpenCV's
    # fill and 1.42x with its outlines shrunk by 0.45 px: on the analytic
    # walkers the true elbow moves little, frozen-mean 6-7 deg) -- a guard
    # against them getting worse, not a claim that they are good.
    for group, median_limit in (("shoulders", 0.85), ("elbows", 1.5)):
        ratios = [s["rmse"][group] / b[group] for _spec, s, b in population_results]
        assert _pct(ratios, 50) <= median_limit, (group, sorted(ratios))
