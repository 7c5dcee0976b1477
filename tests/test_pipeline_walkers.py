"""A job on a shot with two walkers one after another replaces both (walkswap run)."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow

N, DELAY, FIRST, EMPTY = 30, 22, 1001, 12


@pytest.fixture(scope="module")
def two_walker_job(tmp_path_factory):
    from walkswap.avatar import default_rig_path
    from walkswap.io import write_image
    from walkswap.pipeline import run_job
    from walkswap.testing import synthetic_walker

    root = tmp_path_factory.mktemp("walkers")
    (root / "frames").mkdir()
    with synthetic_walker(n_frames=N, width=320, height=180, seed=4) as shot:
        bg = shot.plate
        frames = {f: img for f, img in shot.frames()}
        alpha = {f: shot.true_alpha(f) for f in frames}
        numbers = list(frames)
    # the second walker is the first one DELAY frames later, drawn over the
    # first; EMPTY frames of the room before and after, as real shots have
    truth = {}
    for i in range(-EMPTY, N + DELAY + EMPTY):
        out = bg.copy()
        cover = [np.zeros(bg.shape[:2], np.float32), np.zeros(bg.shape[:2], np.float32)]
        for w, j in enumerate((i, i - DELAY)):
            if 0 <= j < N:
                f = numbers[j]
                a = alpha[f][..., None]
                premult = frames[f] - (1.0 - a) * bg
                out = premult + (1.0 - a) * out
                cover[w] = alpha[f]
        truth[FIRST + EMPTY + i] = cover
        write_image(root / "frames" / f"shot.{FIRST + EMPTY + i:04d}.png", np.clip(out, 0, 1))
    job = root / "job.yaml"
    job.write_text(f"input:\n  pattern: frames/shot.####.png\n"
                   f"avatar:\n  rig: {default_rig_path()}\n"
                   f"output:\n  dir: out\n  preview: false\n  render: true\n")
    result = run_job(job, progress=False, log=lambda _text: None)
    return root / "out", truth, result


def test_every_walker_gets_a_track_and_an_avatar(two_walker_job):
    from walkswap.io import read_layers
    from walkswap.tracks import read_tracks

    out, truth, result = two_walker_job
    first, second = read_tracks(out / "tracks.json"), read_tracks(out / "tracks.w2.json")
    assert first.walker["index"] == 1 and second.walker["index"] == 2
    assert first.walker["count"] == second.walker["count"] == 2
    assert (out / "tracks.w2.bvh").is_file()
    assert (out / "render" / "w2").is_dir()
    # each walker's avatar is where that walker was, in the passes' merged avatar
    hits = {0: [], 1: []}
    for frame, cover in truth.items():
        layers = read_layers(out / "passes" / f"walkswap.{frame:04d}.exr")
        avatar = layers["avatar.A"] > 0.5
        for w in (0, 1):
            person = cover[w] > 0.5
            if person.sum() > 200:
                hits[w].append((avatar & person).sum() / person.sum())
    for w in (0, 1):
        assert len(hits[w]) >= 20
        assert np.median(hits[w]) > 0.5, (w, np.median(hits[w]))


def test_rerun_is_up_to_date(two_walker_job):
    from walkswap.pipeline import run_job

    out, _truth, _result = two_walker_job
    again = run_job(out.parent / "job.yaml", progress=False, log=lambda _text: None)
    assert set(again["stages"].values()) == {"skipped"}


def test_the_composite_removes_every_replaced_walker(two_walker_job):
    """The cleanup matte covers both walkers where they are in view (the clean plate
    replaces them under the avatars), and the frames without a walker are the
    shot's own frames."""
    from walkswap.io import read_layers

    out, truth, _result = two_walker_job
    covered = {0: [], 1: []}
    for frame, cover in truth.items():
        layers = read_layers(out / "passes" / f"walkswap.{frame:04d}.exr")
        cu = layers["cleanup.A"]
        if max(c.max() for c in cover) == 0:
            assert cu.max() == 0.0, frame
        for w in (0, 1):
            person = cover[w] > 0.5
            if person.sum() > 200:
                covered[w].append(np.mean(cu[person] == 1.0))
    for w in (0, 1):
        assert len(covered[w]) >= 20
        assert np.median(covered[w]) > 0.99 and np.min(covered[w]) > 0.9, (w, covered[w])


def test_a_walker_the_job_does_not_replace_stays(two_walker_job, tmp_path):
    """``matcher.walker: 1``: the second walker is neither tracked nor removed: where
    it walks alone the composite is the shot's frame over its body."""
    import shutil

    from walkswap.io import read_layers, read_rgb
    from walkswap.pipeline import run_job

    out, truth, _result = two_walker_job
    root = out.parent
    shutil.copytree(out, tmp_path / "out", copy_function=shutil.copy2)
    job = tmp_path / "job.yaml"
    job.write_text((root / "job.yaml").read_text().replace(
        "frames/shot", str(root / "frames" / "shot")) + "matcher:\n  walker: 1\n")
    run_job(job, progress=False, log=lambda _text: None)
    kept, removed = [], []
    for frame, cover in truth.items():
        first, second = cover[0] > 0.5, cover[1] > 0.5
        layers = read_layers(tmp_path / "out" / "passes" / f"walkswap.{frame:04d}.exr")
        cu = layers["cleanup.A"]
        if second.sum() > 200 and not first.any():
            comp = np.stack([layers[c] for c in "RGB"], axis=-1)
            src = read_rgb(root / "frames" / f"shot.{frame:04d}.png")
            kept.append(np.mean(cu[second] == 0.0))
            np.testing.assert_allclose(comp[second & (cu == 0)], src[second & (cu == 0)],
                                       atol=2e-3)
        if first.sum() > 200:
            removed.append(np.mean(cu[first] == 1.0))
    assert len(kept) >= 5 and np.min(kept) > 0.99, kept
    assert len(removed) >= 20 and np.median(removed) > 0.99, removed
