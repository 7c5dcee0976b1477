"""Synthetic shots for the matcher tests: true motion, noisy mattes from the
real plate and matte stages (not the true mattes)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from walkswap.camera import CameraSetup


@dataclass
class MatchCase:
    frames: np.ndarray
    mattes: np.ndarray          # (N, H, W) bool, from histogram-mode plate + difference matte
    setup: CameraSetup
    params: np.ndarray          # (N, 9) true motion
    stance: tuple
    true_mattes: np.ndarray


def _make_case(**kwargs) -> MatchCase:
    from walkswap.background import build_plate
    from walkswap.background.histogram import HistogramModeBackground
    from walkswap.matte import compute_matte
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(**kwargs)
    # Keep the rendered frames as half floats: two passes of the plate and
    # one of the matte must not render the shot three times.
    frames = [(f, img.astype(np.float16)) for f, img in shot.frames()]
    plate = build_plate(HistogramModeBackground(),
                        lambda: ((f, im.astype(np.float32)) for f, im in frames))
    mattes = np.stack([compute_matte(im.astype(np.float32), plate) for _f, im in frames])
    true = np.stack([shot.true_matte(f) for f in shot.frame_numbers])
    return MatchCase(frames=np.array(shot.frame_numbers), mattes=mattes, setup=shot.setup,
                     params=np.array(shot.params), stance=tuple(shot.stance),
                     true_mattes=true)


@pytest.fixture(scope="session")
def side_case():
    """1280x720, 100 frames, side-on, analytic walking curves."""
    return _make_case(n_frames=100, width=1280, height=720, direction_deg=0.0,
                      motion="curves", seed=2)


@pytest.fixture(scope="session")
def diagonal_case(shared):
    """1280x720, 100 frames, 35° to the image plane, real motion capture."""
    bvh = shared("realdata", "mocap", "cmu_02_01_walk.bvh")
    return _make_case(n_frames=100, width=1280, height=720, direction_deg=35.0,
                      motion="mocap", seed=3, bvh_path=bvh)


@pytest.fixture(scope="session")
def make_case():
    """The factory itself, for tests that build shots of their own from a case."""
    return _make_case
