"""Bounded memory: 300 frames of 1080p through histogram-mode stay under 2 GB RSS."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_plate.py"


@pytest.mark.slow
def test_300_frames_of_1080p_fit_in_2_gb():
    if not BENCH.exists():
        pytest.skip("benchmarks/bench_plate.py is not in this tree")
    # A fresh interpreter, so that only this model's memory is measured.
    cmd = [sys.executable, str(BENCH), "--child-memory", "histogram-mode", "--width", "1920",
           "--height", "1080", "--frames", "300"]
    done = subprocess.run(cmd, capture_output=True, text=True, check=True, timeout=600)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["peak_mib"] < 2048, result
