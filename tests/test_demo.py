"""``walkswap demo``: the sample-shot job run end to end, on a small shot."""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.demo import DEMO_JOB, run_demo

SMALL_SHOT = dict(n_frames=30, width=320, height=180, first_frame=1001, direction_deg=0.0,
                  occluder=True, seed=7)


@pytest.mark.slow
def test_demo_is_a_job_that_removes_the_walker_and_reruns_nothing(tmp_path):
    from scipy.ndimage import binary_dilation

    from walkswap.io import open_sequence, read_layers, read_rgb
    from walkswap.jobfile import load_job
    from walkswap.pipeline import run_job
    from walkswap.tracks import read_tracks

    out = tmp_path / "demo"
    files = run_demo(out, quiet=True, shot=SMALL_SHOT)

    track = read_tracks(files["tracks"])
    assert list(track.frames) == list(range(1001, 1031))
    assert np.median(track.scores) > 0.75       # the walker passes behind a pillar

    # Where the true walker was and the avatar and its shadow are not, the
    # composite shows the shot's true background: the walker is removed.
    background = read_rgb(out / "shot" / "truth" / "background.png")
    true_mattes = open_sequence(str(out / "shot" / "truth" / "matte.####.png"))
    composites = open_sequence(files["composite"])
    passes = open_sequence(files["passes"])
    assert len(composites) == len(passes) == 30
    errors = []
    for frame in range(1004, 1030, 3):
        layers = read_layers(passes.path(frame))
        covered = binary_dilation((layers["avatar.A"] > 0) | (layers["shadow.A"] > 0.01))
        walker_only = true_mattes.read_mask(frame) & ~covered
        comp = read_rgb(composites.path(frame))
        errors.append(np.abs(comp - background)[walker_only].ravel())
    errors = np.concatenate(errors)
    assert errors.size > 3 * 100            # (the avatar covers most of the walker)
    assert np.mean(errors) < 0.01 and np.percentile(errors, 95) < 0.03, \
        (np.mean(errors), np.percentile(errors, 95))

    sheet = read_rgb(files["contact sheet"])
    assert sheet.shape[0] > 2 * 180 and sheet.shape[1] > 4 * 320 * 0.5

    # the job file is an ordinary job: it loads, and running it again (what
    # `walkswap run demo.job.yaml` does) finds every stage up to date
    job = load_job(out / DEMO_JOB)
    assert job.output.dir == str(out)
    again = run_job(job, progress=False)
    assert set(again["stages"].values()) == {"skipped"}, again["stages"]
    assert run_demo(out, quiet=True, shot=SMALL_SHOT)["tracks"] == files["tracks"]
