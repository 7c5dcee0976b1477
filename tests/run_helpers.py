"""Shared by the tests that compare ways of running one job (test_chunks.py,
test_dask.py, test_jobs.py): writing the job file beside a shot, and hashing
its outputs (``from run_helpers import ...``)."""

import hashlib
from pathlib import Path

from walkswap.pipeline import LOCK_DIR, MANIFEST_NAME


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
