"""``walkswap demo``: the whole pipeline on the bundled synthetic sample shot.

The sample shot (a side-on walk behind a pillar, rendered with known motion)
is generated on first use into ``<output>/shot`` and reused afterwards.  The
demo is an ordinary job (``<output>/demo.job.yaml``) run by
:func:`walkswap.pipeline.run_job`, so it writes what ``walkswap run`` writes
and a second run skips the stages that are up to date.

A front door like the CLI (docs/design.md §11): nothing in the library
imports this module.
"""

from __future__ import annotations

import os
import time

from walkswap import logs
from walkswap.validate import check_output_folder

__all__ = ["DEMO_SHOT", "DEMO_JOB", "ensure_demo_shot", "run_demo", "write_demo_job"]

#: The sample shot: 1280x720, 100 frames from 1001, side-on, behind a pillar.
DEMO_SHOT = dict(n_frames=100, width=1280, height=720, first_frame=1001,
                 direction_deg=0.0, occluder=True, seed=7)


def ensure_demo_shot(directory, *, quiet=False, shot=None) -> dict:
    """Generate the demo shot into ``directory`` unless it is already there.

    ``shot``: keyword arguments of :func:`walkswap.testing.synthetic_walker`
    instead of :data:`DEMO_SHOT`.
    """
    from walkswap.testing import synthetic_walker

    marker = os.path.join(directory, "camera.yaml")
    paths = {"frames": os.path.join(directory, "frames", "shot.####.png"),
             "camera": marker}
    if os.path.exists(marker):
        return paths
    if not quiet or logs.is_configured():
        logs.info(f"generating the sample shot in {directory} ...")
    walker = synthetic_walker(**(DEMO_SHOT if shot is None else shot))
    written = walker.write(directory, fmt="png")
    paths.update({k: v for k, v in written.items() if isinstance(v, str)})
    return paths


def default_avatar_path() -> str:
    """The default avatar's rig file (package data): :func:`walkswap.avatar.default_rig_path`."""
    from walkswap.avatar.rig import default_rig_path

    return default_rig_path()


DEMO_JOB = "demo.job.yaml"


def write_demo_job(output, shot_paths) -> str:
    """Write the demo's job file into ``output`` (atomically); returns its path.

    Paths in it are relative to ``output`` where they lie inside it, so the
    folder can be moved; the avatar is the package's default one.
    """
    import yaml

    from walkswap.io import atomic_write_text

    def rel(path):  # a path outside stays absolute: the job resolves against its folder
        return _relative_inside(os.path.abspath(path), output)

    job = {
        "input": {"pattern": rel(shot_paths["frames"])},
        "camera": {"file": rel(shot_paths["camera"])},
        "background": {"model": "histogram-mode"},
        "matcher": {"name": "stepwise"},
        "avatar": {"rig": rel(default_avatar_path())},
        "occlusion": {"mode": "estimated"},
        "shadow": {"enabled": True},
        "output": {"dir": ".", "formats": ["exr", "png"], "qc": True, "render": True},
    }
    path = os.path.join(output, DEMO_JOB)
    text = ("# walkswap demo job (written by `walkswap demo`; rerun with\n"
            "# `walkswap run " + DEMO_JOB + "` from this folder, see docs/jobfile.md)\n"
            + yaml.safe_dump(job, sort_keys=False))
    atomic_write_text(path, text)
    return path


def write_contact_sheet(path, files, *, rows=4) -> str:
    """Plate frame, matte, model fit and composite of a few frames, from a run's outputs."""
    import numpy as np

    from walkswap.io import frame_path, open_sequence, read_rgb
    from walkswap.matte import read_mattes
    from walkswap.qc import contact_sheet, matte_image, overlay_frame, write_png_u8
    from walkswap.tracks import read_tracks

    track = read_tracks(files["tracks"])
    seq = open_sequence(files["input"], frames=list(track.frames))
    mattes = read_mattes(seq, files["matte"])
    picks = np.linspace(0, len(seq) - 1, rows + 2).round().astype(int)[1:-1]
    table = []
    for i in picks:
        frame = seq.frames[i]
        image = seq.read(frame)
        fit = overlay_frame(image, matte=mattes[i],
                            joints2d={k: v[i] for k, v in track.joints2d.items()},
                            label=str(frame), score=float(track.scores[i]))
        comp = read_rgb(frame_path(files["composite"], frame))
        table.append([overlay_frame(image, label=str(frame)), matte_image(mattes[i]), fit,
                      overlay_frame(comp, label=str(frame))])
    sheet = contact_sheet(table, labels=["plate", "matte", "model fit", "composite"],
                          title=f"walkswap demo: {len(seq)} frames, "
                                f"{track.summary.get('message', '')}")
    write_png_u8(path, sheet)
    return path


def _relative_inside(path, base=os.curdir) -> str:
    """``path`` relative to ``base`` where it lies inside it, else as given."""
    path = os.fspath(path)
    try:
        rel = os.path.relpath(path, base)
    except ValueError:          # another drive
        return path
    return path if rel == os.pardir or rel.startswith(os.pardir + os.sep) else rel


def run_demo(output, *, quiet=False, shot=None, force=False) -> dict:
    """The pipeline on the demo shot, as a job: ``walkswap run`` plus a contact sheet.

    Generates the sample shot on first use, writes ``demo.job.yaml`` into
    ``output`` and runs it with :func:`walkswap.pipeline.run_job` — plate,
    matte, track and QC, occlusion, avatar render, contact shadow,
    composite and passes, ``preview.mp4`` where ffmpeg is installed — so a
    second run skips what is up to date.  Then writes
    ``contact_sheet.png`` from the outputs.

    Parameters
    ----------
    output : str or os.PathLike
        The demo folder.
    quiet : bool
        No progress bars or stage lines (where the ``walkswap`` logger is
        configured, as by the CLI, the lines go to it and its levels decide).
    shot : dict, optional
        Keyword arguments of :func:`walkswap.testing.synthetic_walker` for a
        different sample shot (default :data:`DEMO_SHOT`); used by the tests
        for a small one.
    force : bool
        Rerun every stage.
    """
    from walkswap.pipeline import run_job

    output = check_output_folder(output, create=True)
    t0 = time.monotonic()
    shot_paths = ensure_demo_shot(os.path.join(output, "shot"), quiet=quiet, shot=shot)
    job_path = write_demo_job(output, shot_paths)
    result = run_job(job_path, force=force, progress=not quiet,
                     log=None)
    files = dict(result["files"], input=shot_paths["frames"])
    sheet = write_contact_sheet(os.path.join(output, "contact_sheet.png"), files)
    results = {"shot": shot_paths["frames"], "job": job_path, **result["files"],
               "contact sheet": sheet}
    if not quiet or logs.is_configured():
        logs.info(f"demo finished in {time.monotonic() - t0:.0f} s; results in {output}:")
        for key, value in results.items():
            logs.info(f"  {key:<13} {_relative_inside(value)}")
    return results
