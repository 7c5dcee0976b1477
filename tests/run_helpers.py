"""Shared by the tests that compare ways of running one job (test_chunks.py,
test_dask.py, test_jobs.py): the shot, writing the job file beside it,
running the command line, and hashing the outputs (``from run_helpers import ...``)."""

import hashlib
import subprocess
import sys
from pathlib import Path

from walkswap.pipeline import LOCK_DIR, MANIFEST_NAME


def write_shot(root: Path, *, n_frames: int, seed: int) -> Path:
    """The small synthetic shot these tests run (160x90, behind a pillar) in ``root/shot``;
    returns ``root``."""
    from walkswap.testing import synthetic_walker

    synthetic_walker(n_frames=n_frames, width=160, height=90, occluder=True,
                     seed=seed).write(root / "shot", fmt="png")
    return root


def cli(*args, check=True, timeout=600) -> subprocess.CompletedProcess:
    """``python -m walkswap.cli ARGS``; with ``check``, asserts exit status 0."""
    proc = subprocess.run([sys.executable, "-m", "walkswap.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def write_job(root: Path, name: str, template: str, **fields) -> Path:
    """``root/name/job.yaml`` from ``template`` (``{shot}`` is ``root/shot``,
    ``{rig}`` the default avatar, ``fields`` the rest)."""
    from walkswap.avatar import default_rig_path

    folder = root / name
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "job.yaml"
    # the same shot for every job (by the same absolute path: it is in the outputs' metadata)
    path.write_text(template.format(shot=root / "shot", rig=default_rig_path(), **fields))
    return path


def output_files(out: Path) -> dict:
    """Every output file's content hash, less the manifest and the lock files."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file() and p.name != MANIFEST_NAME
            and LOCK_DIR not in p.relative_to(out).parts}
