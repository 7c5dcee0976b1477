"""Interrupted runs: `walkswap run` killed with SIGKILL at random moments.

After every kill no file in the output folder is a partial write (only
hidden ``.tmp-`` files may be left), and after a final, uninterrupted rerun
the outputs are byte for byte those of a run that was never interrupted, and
no temporary is left.
"""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow

KILLS = 20
TIME_LIMIT_S = 150


def _job(shot_dir: Path, out: Path) -> Path:
    job = out.parent / f"{out.name}.yaml"
    job.write_text(f"""\
input:
  pattern: {shot_dir / 'frames' / 'shot.####.png'}
camera:
  file: {shot_dir / 'camera.yaml'}
occlusion:
  mode: estimated
output:
  dir: {out}
  formats: [exr, png]
  qc: false
""")
    return job


def _run(job: Path):
    return subprocess.Popen([sys.executable, "-m", "walkswap.cli", "run", str(job), "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _finish(proc) -> tuple[int, str]:
    """Wait for ``proc``; its exit status and stderr (pipes closed)."""
    _, err = proc.communicate(timeout=TIME_LIMIT_S)
    return proc.returncode, err.decode(errors="replace")


def _files(out: Path) -> dict:
    return {str(p.relative_to(out)): p for p in sorted(out.rglob("*")) if p.is_file()}


def _check_complete(out: Path) -> None:
    from walkswap.io import read_image
    from walkswap.tracks.bvh import read_bvh

    for name, path in _files(out).items():
        if Path(name).name.startswith("."):
            continue                    # a temporary file of a killed write
        if path.suffix in (".png", ".exr"):
            read_image(str(path))       # raises on a truncated image
        elif path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".bvh":
            read_bvh(str(path))


def test_killed_runs_leave_no_partial_files_and_resume_to_the_same_result(tmp_path):
    from walkswap.testing import synthetic_walker

    shot_dir = tmp_path / "shot"
    synthetic_walker(n_frames=20, width=320, height=180, occluder=True, seed=3).write(
        str(shot_dir), fmt="png")
    env_start = time.monotonic()

    ref = tmp_path / "ref"
    t0 = time.monotonic()
    code, err = _finish(_run(_job(shot_dir, ref)))
    assert code == 0, err
    duration = time.monotonic() - t0

    out = tmp_path / "killed"
    job = _job(shot_dir, out)
    rng = np.random.default_rng(20261213)
    kills = 0
    while kills < KILLS and time.monotonic() - env_start < TIME_LIMIT_S:
        proc = _run(job)
        # kill early in each run: resumed runs start later in the pipeline,
        # so the kills still reach every stage
        time.sleep(float(rng.uniform(0.2, max(0.6 * duration, 0.5))))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            _finish(proc)
            kills += 1
            if out.exists():
                _check_complete(out)
            continue
        code, err = _finish(proc)
        if code != 0:
            pytest.fail(err)
        else:
            # it finished before the kill: start over from scratch
            # so that the later kills hit the early stages too
            for p in sorted(out.rglob("*"), reverse=True):
                p.unlink() if p.is_file() else p.rmdir()
    assert kills >= 5, f"only {kills} kills landed within the time limit"
    code, err = _finish(_run(job))
    assert code == 0, err

    got, want = _files(out), _files(ref)
    visible = {k: v for k, v in got.items() if not Path(k).name.startswith(".")}
    assert set(visible) == set(want)
    bad = [name for name, path in want.items() if not name.endswith("manifest.json")
           and visible[name].read_bytes() != path.read_bytes()]
    assert not bad, f"differ from the uninterrupted run: {bad[:5]}"
    # every stage clears the temporaries its killed runs left
    leftovers = [k for k in got if Path(k).name.startswith(".")]
    assert not leftovers, leftovers
