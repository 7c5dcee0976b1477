"""``walkswap submit JOB --farm opencue``: a job file as an OpenCue job.

The job is built with OpenCue's own Python API, pyoutline
(``pip install walkswap[opencue]``): an :class:`outline.Outline` with one
layer per stage of :data:`walkswap.pipeline.PIPELINE` that the job has,

- the plate as map-reduce: ``plate_chunks`` (a partial per chunk of
  frames, ``walkswap run JOB --stage plate --frames A-B``) and
  ``plate_merge`` (``walkswap run JOB --stage plate``, one frame);
- a per-frame stage (matte, refine, qc, render, composite) as a
  :class:`~outline.modules.shell.Shell` layer over the shot's frames in
  chunks of ``chunk`` frames, each chunk running
  ``walkswap run JOB --stage NAME --frames #FRAME_START#-#FRAME_END#``
  (Cuebot fills in the chunk's first and last frame);
- a whole-shot stage (track, occlusion, preview) as a
  :class:`~outline.modules.shell.ShellCommand` layer (one frame) running
  ``walkswap run JOB --stage NAME``.

The layers are the stage graph (:func:`walkswap.pipeline.stage_graph`, the
tasks the Dask runner runs too) with each stage's frame chunks gathered
into one layer.  Each layer depends on the layers of the stages it reads:
frame by frame where both are per-frame (their chunks line up: same range,
same chunk size), layer on layer otherwise.  For the demo job that is
plate chunks → plate merge → matte chunks → track → refine, qc, occlusion
→ render chunks → composite chunks → preview.  A chunk as long as the shot
gives one task per stage (no plate partials; layers named after stages).

:func:`job_spec` is the XML job spec pyoutline serialises for Cuebot
(``--dry-run`` prints it; no Cuebot is contacted and no pyoutline config is
needed: pyoutline ships a default one); :func:`launch` submits it.  The
outline's session folder goes to a scratch folder that is removed
afterwards: the layers run plain ``walkswap`` command lines, not
pyoutline's ``pycuerun`` wrapper, so nothing on the farm reads it.
See docs/farm.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import shlex

from walkswap.errors import InputError, WalkswapError

__all__ = ["DEFAULT_CHUNK", "FRAME_TOKENS", "MISSING_OPENCUE", "FarmLayer", "farm_layers",
           "build_outline", "job_spec", "launch", "job_name"]

#: Frames per chunk of a per-frame layer unless ``--chunk`` says otherwise: the
#: matte's temporal segment (docs/farm.md), so no matte chunk recomputes frames.
DEFAULT_CHUNK = 32
#: The frame range of a chunk in a command line, filled in by Cuebot.
FRAME_TOKENS = "#FRAME_START#-#FRAME_END#"
MISSING_OPENCUE = ("OpenCue's Python API (opencue-pyoutline) is not installed; "
                   "pip install 'walkswap[opencue]'")

# The layers of the plate's map-reduce.
PLATE_CHUNKS = "plate_chunks"
PLATE_MERGE = "plate_merge"


@dataclasses.dataclass(frozen=True)
class FarmLayer:
    """One layer of the farm job.

    Attributes
    ----------
    name : str
        Layer name (``plate_chunks``, ``plate_merge``, or the stage's name).
    stage : str
        The pipeline stage it runs.
    frames : tuple of int or None
        The frames it covers in chunks; None: a whole-shot layer (one task).
    chunk : int
        Frames per task (1 for a whole-shot layer).
    command : tuple of str
        The command line, each part shell-quoted where needed.
    depends : tuple of (str, str)
        ``(layer name, "frame" or "layer")``: frame-by-frame or
        layer-on-layer dependencies.
    """

    name: str
    stage: str
    frames: tuple | None
    chunk: int
    command: tuple
    depends: tuple = ()


def _job_frames(job) -> list:
    from walkswap.io import open_sequence

    inp = job.input
    frames = list(inp.frames) if isinstance(inp.frames, tuple) else inp.frames
    return list(open_sequence(inp.spec, frames=frames, allow_gaps=inp.allow_gaps).frames)


def farm_layers(job, *, chunk: int = DEFAULT_CHUNK, executable: str = "walkswap",
                frames=None, tasks=None) -> tuple:
    """The layers of a job on a farm, in run order: the stage graph, chunks as layers.

    The tasks of the stage graph (:func:`walkswap.pipeline.stage_graph`)
    are grouped into layers: a stage's frame chunks into one layer over the
    shot's frames with ``chunk`` frames per task (Cuebot cuts the same
    chunks), a whole-shot task into a one-task layer.  A chunk waiting on
    the same chunk of another layer is a frame-by-frame dependency, any
    other a layer-on-layer one.

    Parameters
    ----------
    job : walkswap.jobfile.Job
        The loaded job; its file must be where the farm's machines see it
        (shared storage): the command lines name it by its absolute path.
    chunk : int
        Frames per task of a per-frame layer.
    executable : str
        How the farm's machines run walkswap.
    frames : sequence of int, optional
        The shot's frames (default: the job's input sequence, read here).
    tasks : list, optional
        The stage graph (default: the job's, with ``chunk``).

    Returns
    -------
    tuple of FarmLayer
    """
    from walkswap.pipeline import frame_chunks, stage_graph

    if not isinstance(chunk, int) or isinstance(chunk, bool) or chunk < 1:
        raise InputError(f"--chunk: expected a whole number of frames of at least 1, "
                         f"got {chunk!r}")
    frames = tuple(sorted(int(f) for f in (_job_frames(job) if frames is None else frames)))
    if tasks is None:
        tasks = stage_graph(job, chunk=chunk)
    job_path = os.path.abspath(job.path)
    partials = any(t.stage == "plate" and t.frames is not None for t in tasks)

    def layer_name(task):
        if task.stage == "plate" and partials:
            return PLATE_CHUNKS if task.frames is not None else PLATE_MERGE
        return task.stage

    by_id = {t.id: t for t in tasks}
    order, members = [], {}
    for t in tasks:
        name = layer_name(t)
        if name not in members:
            order.append(name)
            members[name] = []
        members[name].append(t)

    layers = []
    for name in order:
        group = members[name]
        chunked = group[0].frames is not None
        if chunked and [t.frames for t in group] != frame_chunks(frames, chunk):
            raise RuntimeError(f"layer {name}: the stage graph's chunks are not Cuebot's "
                               f"chunks of {chunk} frames")
        depends = {}
        for t in group:
            for dep in t.deps:
                on = by_id[dep]
                kind = "frame" if chunked and on.frames is not None else "layer"
                on_name = layer_name(on)
                if on_name != name:
                    # one layer-on-layer wait stands for any frame-by-frame ones
                    if depends.get(on_name) != "layer":
                        depends[on_name] = kind
        parts = [shlex.quote(executable), "run", shlex.quote(job_path), "--stage", group[0].stage]
        if chunked:
            parts += ["--frames", FRAME_TOKENS]
        layers.append(FarmLayer(name, group[0].stage, frames if chunked else None,
                                chunk if chunked else 1, tuple(parts), tuple(depends.items())))
    return tuple(layers)


def job_name(job) -> str:
    """A default OpenCue job name: the job file's name without ``.yaml``, in [A-Za-z0-9_-]."""
    stem = os.path.basename(job.path)
    for ext in (".yaml", ".yml"):
        if stem.lower().endswith(ext):
            stem = stem[:-len(ext)]
    return re.sub(r"[^A-Za-z0-9_-]+", "_", stem).strip("_") or "walkswap"


def _import_outline():
    """pyoutline's modules, or one clear line where OpenCue is not installed."""
    try:
        import outline
        import outline.cuerun
        import outline.modules.shell
    except ImportError:
        raise WalkswapError(MISSING_OPENCUE) from None
    return outline


def _frame_range(frames) -> str:
    import fileseq

    return fileseq.FrameSet.framesToFrameRange(sorted(frames))


def build_outline(layers, *, name: str, show: str | None = None, shot: str | None = None):
    """An :class:`outline.Outline` of ``layers`` (from :func:`farm_layers`).

    ``show`` and ``shot`` default to pyoutline's (``SHOW`` and ``SHOT`` in
    the environment, else its config's ``default_show``/``default_shot``).
    """
    outline = _import_outline()
    from outline.modules.shell import Shell, ShellCommand

    shot_frames = sorted({f for layer in layers if layer.frames for f in layer.frames})
    ol = outline.Outline(name, frame_range=_frame_range(shot_frames) if shot_frames else None,
                         show=show, shot=shot)
    made = {}
    for layer in layers:
        if layer.frames is None:
            obj = ShellCommand(layer.name, command=list(layer.command))
        else:
            obj = Shell(layer.name, command=list(layer.command),
                        range=_frame_range(layer.frames), chunk=layer.chunk)
        ol.add_layer(obj)
        made[layer.name] = obj
    for layer in layers:
        for on, kind in layer.depends:
            if kind == "frame":
                made[layer.name].depend_on(made[on])      # frame by frame
            else:
                made[layer.name].depend_all(made[on])     # layer on layer
    return ol


@contextlib.contextmanager
def _scratch_session(outline):
    """pyoutline's session folder in a temporary folder; its environment change undone."""
    import tempfile

    old_dir = outline.config.get("outline", "session_dir", raw=True)
    old_shot = os.environ.get("SHOT")
    with tempfile.TemporaryDirectory(prefix="walkswap-outline-") as scratch:
        outline.config.set("outline", "session_dir", scratch.replace("%", "%%"))
        try:
            yield
        finally:
            outline.config.set("outline", "session_dir", old_dir)
            if old_shot is None:
                os.environ.pop("SHOT", None)      # the launcher sets it
            else:
                os.environ["SHOT"] = old_shot


def job_spec(ol, **flags) -> str:
    """The OpenCue job spec (XML) pyoutline serialises for ``ol``; contacts no Cuebot.

    ``flags``: pyoutline launcher flags (``pause``, ``priority``, ...).
    """
    outline = _import_outline()
    launcher = outline.cuerun.OutlineLauncher(ol, **flags)
    with _scratch_session(outline):
        return launcher.serialize(use_pycuerun=False)


def launch(ol, *, cuebot: str | None = None, **flags) -> list:
    """Submit ``ol`` to a Cuebot; returns pyoutline's list of launched jobs.

    ``cuebot``: ``HOST`` or ``HOST:PORT`` (default: OpenCue's own config,
    e.g. the ``CUEBOT_HOSTS`` environment variable).  Raises
    :class:`~walkswap.errors.WalkswapError` (one line) where no Cuebot
    answers.
    """
    outline = _import_outline()
    import opencue.exception
    import outline.exception

    launcher = outline.cuerun.OutlineLauncher(ol, server=cuebot or False, **flags)
    try:
        with _scratch_session(outline):
            return launcher.launch(use_pycuerun=False)
    except (opencue.exception.CueException, outline.exception.OutlineException) as exc:
        raise WalkswapError(f"OpenCue did not take the job: {exc} (give --cuebot HOST, or "
                            "set CUEBOT_HOSTS; --dry-run prints the job spec without a "
                            "Cuebot)") from None
