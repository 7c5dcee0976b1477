"""``walkswap run JOB``: the whole pipeline from one job file, with skipping.

Stages, in order: plate, matte, track (and qc when asked), occlusion, render,
composite, preview (the H.264 movie, where ffmpeg is installed).  Each
stage's key is a hash of its part of the job, the files it reads (sizes and
modification times, or the content of small files) and the keys of the
stages it depends on.  ``walkswap-manifest.json`` in the output
folder records the key and the outputs of every finished stage; a stage
whose key is unchanged and whose outputs all exist is skipped.  Changing the
avatar therefore reruns render, composite and preview only.  See
docs/jobfile.md.

Every stage is declared once, as a :class:`Stage` record in
:data:`PIPELINE` (name, inputs, settings that go into its key, outputs,
per-frame or whole-shot, and its function, which calls down into the
stage functions of the domain modules); :func:`run_job` is a loop over
them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time

from walkswap import logs
from walkswap.errors import InputError
from walkswap.validate import check_output_folder, plugin_passes

__all__ = ["MANIFEST_NAME", "PIPELINE", "STAGES", "Stage", "run_job"]

MANIFEST_NAME = "walkswap-manifest.json"
MANIFEST_VERSION = 1
# Files up to this size are fingerprinted by content, larger ones by size and mtime.
_SMALL_FILE = 1 << 20


def _hash(obj) -> str:
    text = json.dumps(obj, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:20]


def _fingerprint(path) -> list:
    """Identify a file's content cheaply: a content hash when small, else size and mtime."""
    try:
        st = os.stat(path)
    except OSError:
        return [os.fspath(path), None]
    if st.st_size <= _SMALL_FILE:
        with open(path, "rb") as fh:
            return [os.fspath(path), hashlib.sha256(fh.read()).hexdigest()[:20]]
    return [os.fspath(path), st.st_size, st.st_mtime_ns]


def _tree_fingerprint(directory) -> list:
    out = []
    for base, dirs, files in os.walk(directory):
        dirs.sort()
        out.extend(_fingerprint(os.path.join(base, f)) for f in sorted(files))
    return out


def _section(obj) -> dict:
    return dataclasses.asdict(obj)


class _Run:
    """One pipeline run: the manifest, the stage bookkeeping and the lazy data."""

    def __init__(self, job, *, force, progress, log):
        self.job = job
        self.force = force
        self.progress = progress
        if log is None:
            log = logs.info
        # with the walkswap logger configured (the CLI), its levels decide what is shown
        self.log = log if progress or logs.is_configured() else (lambda _text: None)
        self.out = job.output.dir
        self.manifest_path = os.path.join(self.out, MANIFEST_NAME)
        self.manifest = self._read_manifest()
        self.status = {}
        self.keys = {}
        self.frames = []        # the shot's frame numbers (set by run_job)
        self._cache = {}

    # -- manifest -----------------------------------------------------------------
    def _read_manifest(self) -> dict:
        empty = {"walkswap_manifest": MANIFEST_VERSION, "job": self.job.path, "stages": {}}
        try:
            with open(self.manifest_path, encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError):
            return empty   # none yet, or unreadable: everything reruns
        if not isinstance(data, dict) or data.get("walkswap_manifest") != MANIFEST_VERSION \
                or not isinstance(data.get("stages"), dict):
            return empty
        return data

    def _save_manifest(self) -> None:
        from walkswap.io import atomic_write_text

        self.manifest["job"] = self.job.path
        atomic_write_text(self.manifest_path, json.dumps(self.manifest, indent=1,
                                                         sort_keys=True) + "\n")

    def path(self, rel) -> str:
        return os.path.join(self.out, rel)

    @staticmethod
    def warn(text) -> None:
        """A warning line (standard error, or the walkswap logger), shown with ``-q`` too."""
        logs.warning(text)

    def bar(self, label, total):
        from walkswap.progress import Progress

        return Progress(label, total, enabled=None if self.progress else False)

    def stage(self, name, key, outputs, fn) -> None:
        """Run ``fn()`` unless the recorded key matches and ``outputs`` (relative) exist."""
        from walkswap.io.atomic import remove_stale_temporaries

        # a killed run's hidden temporaries of these outputs (and the manifest's)
        stale = remove_stale_temporaries([self.manifest_path, *map(self.path, outputs)])
        if stale:
            self.log(f"{name}: removed {len(stale)} temporary file(s) left by a killed run")
        h = _hash(key)
        self.keys[name] = h
        entry = self.manifest["stages"].get(name)
        logs.debug(f"{name}: key {h}, {len(outputs)} output(s), recorded key "
                   f"{entry.get('key') if isinstance(entry, dict) else None}")
        if not self.force and isinstance(entry, dict) and entry.get("key") == h \
                and entry.get("outputs") == list(outputs) \
                and all(os.path.exists(self.path(o)) for o in outputs):
            self.status[name] = "skipped"
            self.log(f"{name}: up to date")
            return
        # Forget the old record first: a stage killed half-way must not look
        # finished when its old key comes back.
        if self.manifest["stages"].pop(name, None) is not None:
            self._save_manifest()
        t0 = time.monotonic()
        fn()
        seconds = time.monotonic() - t0
        self.manifest["stages"][name] = {"key": h, "outputs": list(outputs),
                                         "seconds": round(seconds, 3),
                                         "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        self._save_manifest()
        self.status[name] = "ran"
        self.log(f"{name}: done ({seconds:.1f} s)")

    # -- lazily loaded data ---------------------------------------------------------
    def cached(self, name, load):
        if name not in self._cache:
            self._cache[name] = load()
        return self._cache[name]

    @property
    def seq(self):
        from walkswap.io import open_sequence

        inp = self.job.input
        frames = list(inp.frames) if isinstance(inp.frames, tuple) else inp.frames
        return self.cached("seq", lambda: open_sequence(inp.spec, frames=frames,
                                                        allow_gaps=inp.allow_gaps))

    @property
    def plate(self):
        from walkswap.io import read_rgb

        # Always the plate as stored (half float), so a rerun of a later
        # stage sees the same plate as a first run.
        return self.cached("plate", lambda: read_rgb(self.path("cleanplate.exr")))

    @property
    def mattes(self):
        from walkswap.matte import read_mattes

        return self.cached("mattes", lambda: read_mattes(self.seq, self.path(MATTE_PATTERN)))

    @property
    def final_mattes(self):
        """The mattes the passes carry: refined after tracking, where the job refines."""
        if not self.job.matte.refine:
            return self.mattes
        from walkswap.matte import read_mattes

        return self.cached("refined", lambda: read_mattes(self.seq, self.path(REFINED_PATTERN)))

    @property
    def track(self):
        from walkswap.tracks import read_tracks

        return self.cached("track", lambda: read_tracks(self.path("tracks.json")))

    @property
    def tracks(self):
        """Every walker's track: ``tracks.json`` first, then ``tracks.wN.json``."""
        def load():
            first = self.track
            if first.walker is None or self.job.matcher.walker is not None:
                return [first]
            from walkswap.tracks import read_tracks

            return [first] + [read_tracks(self.path(walker_file("tracks", k, ".json")))
                              for k in range(2, int(first.walker["count"]) + 1)]

        return self.cached("tracks", load)

    @property
    def occlusion(self):
        from walkswap.io import read_image

        def load():
            img, _names = read_image(self.path("occlusion.png"))
            return img[..., 0] > 0.5

        return self.cached("occlusion", load)


def walker_file(stem, walker, ext) -> str:
    """The output of walker ``walker``: ``tracks.json`` for 1, ``tracks.w2.json`` for 2."""
    return f"{stem}{ext}" if walker == 1 else f"{stem}.w{int(walker)}{ext}"


def _output_walker(n, track) -> int:
    """The walker number of the ``n``-th track in the job's outputs.

    The first track's files are the plain ones (``tracks.json``, ``render/``)
    whichever walker it is (``matcher.walker`` may pick walker 2 alone); the
    others are numbered by their walker.
    """
    return 1 if n == 0 else int(track.walker["index"])


def walker_render_pattern(walker) -> str:
    """Walker ``walker``'s avatar render: ``render/`` for 1, ``render/wN/`` for the others."""
    if walker == 1:
        return RENDER_PATTERN
    return os.path.join("render", f"w{int(walker)}", "avatar.####.exr")


MATTE_PATTERN = os.path.join("matte", "matte.####.png")
REFINED_PATTERN = os.path.join("matte", "refined.####.png")
RENDER_PATTERN = os.path.join("render", "avatar.####.exr")
PASSES_PATTERN = os.path.join("passes", "walkswap.####.exr")
COMPOSITE_PATTERN = os.path.join("composite", "composite.####.png")
PREVIEW_NAME = "preview.mp4"


#: How the preview movie is encoded (part of the preview stage's key).
_PREVIEW_SETTINGS = {"crf": 18, "preset": "fast"}


class _PreviewStream:
    """The preview movie fed while compositing, so its frames need not be read back.

    The frames are the composite as stored: the PNG's codes, or the passes
    EXR's half floats where no PNG is written, so that a movie encoded later
    from the files (:func:`_preview_from_files`) is byte for byte the same.
    A failure here only drops the stream; the preview stage then tries again
    from the files and reports the error.
    """

    def __init__(self, run, shape):
        from walkswap.preview import PreviewWriter, find_ffmpeg

        self.run = run
        self.half = "png" not in run.job.output.formats
        self.writer = None
        if find_ffmpeg() is None:
            return
        try:
            self.writer = PreviewWriter(run.path(PREVIEW_NAME), width=shape[1],
                                        height=shape[0], fps=float(run.track.setup.fps),
                                        **_PREVIEW_SETTINGS)
        except InputError as exc:
            run.log(f"note: {exc.message}; the preview stage tries again")

    def write(self, comp) -> None:
        import numpy as np

        if self.writer is None:
            return
        rgb = comp[..., :3]
        if self.half:
            rgb = rgb.astype(np.float16).astype(np.float32)
        try:
            self.writer.write(rgb)
        except InputError as exc:      # the writer has cleaned up after itself
            self.writer = None
            self.run.log(f"note: {exc.message}; the preview stage tries again")

    def finish(self) -> None:
        if self.writer is None:
            return
        writer, self.writer = self.writer, None
        try:
            writer.close()
        except InputError as exc:
            self.run.log(f"note: {exc.message}; the preview stage tries again")
            return
        self.run._cache["preview_streamed"] = True

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.abort()
            self.writer = None


def _read_png_codes(path):
    """An 8-bit RGB PNG's codes, (H, W, 3) uint8 (no decoding to linear and back)."""
    import cv2

    from walkswap.errors import SequenceError

    bgr = cv2.imread(os.fspath(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SequenceError("cannot read the composite frame", path=path)
    return bgr[..., ::-1]


def _preview_from_files(run, frames, fps) -> None:
    """Encode the preview from the composite frames on disk (PNG, else the passes EXR)."""
    import numpy as np

    from walkswap.io import frame_path, read_layers
    from walkswap.preview import PreviewWriter

    use_png = "png" in run.job.output.formats
    h, w = run.plate.shape[:2]
    try:
        with run.bar("preview", len(frames)) as bar, \
                PreviewWriter(run.path(PREVIEW_NAME), width=w, height=h, fps=fps,
                              **_PREVIEW_SETTINGS) as movie:
            for done, frame in enumerate(frames, 1):
                if use_png:
                    movie.write(_read_png_codes(run.path(frame_path(COMPOSITE_PATTERN, frame))))
                else:
                    layers = read_layers(run.path(frame_path(PASSES_PATTERN, frame)))
                    movie.write(np.stack([layers[c] for c in "RGB"], axis=-1))
                bar(done, len(frames))
    except InputError as exc:
        raise InputError(f"{exc.message} (output.preview: false skips the movie)",
                         path=exc.path) from None


def _frames_of(pattern, frames) -> list:
    from walkswap.io import frame_path

    return [frame_path(pattern, f) for f in frames]


# -- the stages -----------------------------------------------------------------------
#
# Each stage is declared once, as a Stage record; run_job is a loop over
# PIPELINE.  A stage's key is the keys of its upstream stages plus its own
# settings (its part of the job and the files it reads), hashed; the outputs
# are relative to the output folder.  Adding a pass is one more record (and
# its function).

def _always(_run) -> bool:
    return True


@dataclasses.dataclass(frozen=True)
class Stage:
    """One stage of ``walkswap run``, declared once.

    Attributes
    ----------
    name : str
        The stage's name (manifest entry, log lines).
    inputs : tuple of str, or callable
        The stages whose keys go into this one's (a callable ``run -> tuple``
        where that depends on the job); upstream stages run first.
    settings : callable
        ``run -> dict``: the job's part and the fingerprints of the files the
        stage reads, besides its inputs' outputs.
    outputs : callable
        ``run -> list of str``: what it writes, relative to the output folder;
        the stage is skipped when its key is unchanged and they all exist.
    per_frame : bool
        Per-frame work (each frame on its own: matte, qc, render,
        composite), or whole-shot (plate, track, occlusion, preview).
    run : callable
        ``run -> None``: does the work, through the stage functions of the
        domain modules.
    when : callable
        ``run -> bool``: whether the job has this stage at all.
    """

    name: str
    inputs: object
    settings: object
    outputs: object
    per_frame: bool
    run: object
    when: object = _always

    def upstream(self, run) -> tuple:
        return tuple(self.inputs(run) if callable(self.inputs) else self.inputs)

    def key(self, run) -> dict:
        return {**{name: run.keys[name] for name in self.upstream(run)}, **self.settings(run)}


# plate ------------------------------------------------------------------------------
def _plate_settings(run) -> dict:
    seq, job = run.seq, run.job
    if seq.is_movie:
        source = [_fingerprint(seq.pattern)]
    else:
        source = [_fingerprint(seq.path(f))[1:] + [f] for f in run.frames]
    return {"input": _section(job.input), "frames": run.frames, "source": source,
            "background": _section(job.background)}


def _plate_run(run) -> None:
    from walkswap.background import write_plate
    from walkswap.plugins import load_plugin

    job, seq = run.job, run.seq
    passes = plugin_passes(load_plugin("background", job.background.model))
    with run.bar("plate", passes * len(seq)) as bar:
        write_plate(seq, run.path(PLATE_NAME), model=job.background.model,
                    options=job.background.options, progress=bar)
    run._cache.pop("plate", None)
    from walkswap.background.base import few_frames_warning

    warning = few_frames_warning(len(seq))
    if warning:
        run.log(warning)


# matte ------------------------------------------------------------------------------
def _matte_settings(run) -> dict:
    # refining comes after the track: its own stage, not this one's key
    return {"matte": {k: v for k, v in _section(run.job.matte).items() if k != "refine"}}


def _matte_run(run) -> None:
    from walkswap.matte import read_noise, write_mattes

    os.makedirs(run.path("matte"), exist_ok=True)
    with run.bar("matte", len(run.seq)) as bar:
        write_mattes(run.seq, run.plate, run.path(MATTE_PATTERN),
                     options=run.job.matte.options(),
                     noise=read_noise(run.path(PLATE_NAME), run.plate.shape), progress=bar)
    run._cache.pop("mattes", None)


# track ------------------------------------------------------------------------------
def _track_settings(run) -> dict:
    job = run.job
    return {"camera": _section(job.camera),
            "camera_file": [_fingerprint(job.camera.file)] if job.camera.file else [],
            "matcher": _section(job.matcher)}


def _track_run(run) -> None:
    import glob

    from walkswap.match.track import fit_walkers
    from walkswap.tracks import read_tracks, write_tracks
    from walkswap.tracks.bvh import write_bvh

    job = run.job
    cam = job.camera
    chosen = None if job.matcher.walker is None else [job.matcher.walker]
    with run.bar("track", None) as bar:
        tracks = fit_walkers(run.seq, mattes=run.mattes, camera=cam.file, height_m=cam.height_m,
                             focal_px=cam.focal_px, fps=cam.fps, matcher=job.matcher.name,
                             options=job.matcher.options, walkers=chosen, progress=bar)
    # another walker count than last time: no stale walker's files left over
    for stale in glob.glob(run.path("tracks.w*.json")) + glob.glob(run.path("tracks.w*.bvh")):
        os.remove(stale)
    for n, track in enumerate(tracks):
        k = _output_walker(n, track)
        name = walker_file("tracks", k, ".json")
        write_tracks(run.path(name), track)
        who = f"walker {track.walker['index']}: " if len(tracks) > 1 else ""
        for note in track.summary.get("warnings", []):
            run.log(f"note: {who}{note}")
        # Later stages use the track as stored (rounded in the file), so that
        # a resumed run renders exactly what an unbroken one does.
        write_bvh(run.path(walker_file("tracks", k, ".bvh")), read_tracks(run.path(name)))
    run._cache.pop("track", None)
    run._cache.pop("tracks", None)


# refine (the matte again, with the fitted bodies as a prior) -----------------------
def _refine_run(run) -> None:
    import numpy as np

    from walkswap.io import frame_path, write_image
    from walkswap.match.track import model_silhouettes
    from walkswap.matte_refine import refine_matte

    os.makedirs(run.path("matte"), exist_ok=True)
    mattes = run.mattes
    models = [model_silhouettes(t) for t in run.tracks]
    with run.bar("refine", len(run.frames)) as bar:
        for i, ((frame, image), *bodies) in enumerate(zip(run.seq, *models)):
            refined = refine_matte(image, mattes[i], np.logical_or.reduce(bodies))
            write_image(run.path(frame_path(REFINED_PATTERN, frame)),
                        refined.astype(np.float32), bit_depth=8)
            bar(i + 1, len(run.frames))
    run._cache.pop("refined", None)


# qc ---------------------------------------------------------------------------------
def _qc_outputs(run) -> list:
    return [os.path.join("qc", f"qc.{f:04d}.png") for f in run.frames] \
        + [os.path.join("qc", "params.png")]


def _qc_run(run) -> None:
    from walkswap.qc import write_track_qc

    write_track_qc(run.path("qc"), run.seq, run.track, run.mattes)


# occlusion --------------------------------------------------------------------------
def _occlusion_inputs(run) -> tuple:
    if run.job.occlusion.mode == "estimated":
        return ("plate", "matte", "track")
    return ("plate",)


def _occlusion_settings(run) -> dict:
    occ = run.job.occlusion
    return {"occlusion": _section(occ),
            "mask_file": [_fingerprint(occ.mask)] if occ.mask else []}


def _occlusion_run(run) -> None:
    import numpy as np

    from walkswap.io import read_image, write_image
    from walkswap.match.track import model_silhouettes
    from walkswap.occlusion import estimate_occlusion, polygon_mask

    h, w = run.plate.shape[:2]
    occ = run.job.occlusion
    if occ.mode == "none":
        mask = np.zeros((h, w), bool)
    elif occ.mode == "estimated":
        models = [list(model_silhouettes(t)) for t in run.tracks]
        union = [np.logical_or.reduce(per_frame) for per_frame in zip(*models)]
        mask = estimate_occlusion(run.plate, run.mattes, union)
    elif occ.mask is not None:
        img, _names = read_image(occ.mask)
        if img.shape[:2] != (h, w):
            raise InputError(f"occlusion mask is {img.shape[1]}x{img.shape[0]} but the "
                             f"plate is {w}x{h}", path=occ.mask)
        mask = img[..., -1] > 0.5 if img.shape[2] in (2, 4) else img[..., 0] > 0.5
    else:
        mask = polygon_mask([list(p) for p in occ.polygons], w, h)
    write_image(run.path(OCCLUSION_NAME), mask)
    run._cache["occlusion"] = mask


# render -----------------------------------------------------------------------------
def _render_settings(run) -> dict:
    avatar = run.job.avatar
    return {"avatar": _section(avatar),
            "rig_files": _tree_fingerprint(os.path.dirname(avatar.rig))}


def _render_run(run) -> None:
    from walkswap.avatar import load_rig, render_sequence

    rig = load_rig(run.job.avatar.rig)
    tracks = run.tracks
    n = len(run.frames)
    with run.bar("render", n * len(tracks)) as bar:
        for w, track in enumerate(tracks):
            pattern = run.path(walker_render_pattern(_output_walker(w, track)))
            os.makedirs(os.path.dirname(pattern), exist_ok=True)
            render_sequence(rig, track, pattern, frames=run.frames,
                            progress=lambda done, _total, w=w: bar(w * n + done, n * len(tracks)))


# composite --------------------------------------------------------------------------
def _composite_inputs(run) -> tuple:
    refine = ("refine",) if run.job.matte.refine else ()
    return ("plate", "matte") + refine + ("occlusion", "render")


def _composite_settings(run) -> dict:
    o = run.job.output
    return {"shadow": _section(run.job.shadow),
            "output": {"passes": o.passes, "formats": o.formats, "compression": o.compression,
                       "depth": o.depth}}


def _composite_outputs(run) -> list:
    o = run.job.output
    files = []
    if "exr" in o.formats:
        files += _frames_of(PASSES_PATTERN, run.frames)
    if "png" in o.formats:
        files += _frames_of(COMPOSITE_PATTERN, run.frames)
    return files


def _composite_run(run) -> None:
    import numpy as np

    from walkswap.composite import composite_frame, merge_by_depth, merge_shadows, pass_layers
    from walkswap.io import frame_path, read_layers, write_image, write_layers

    job, frames = run.job, run.frames
    o = job.output
    for sub in ("passes", "composite"):
        if (sub == "passes" and "exr" in o.formats) or (sub == "composite"
                                                       and "png" in o.formats):
            os.makedirs(run.path(sub), exist_ok=True)
    plate = run.plate
    final = run.final_mattes if "matte" in o.passes else None
    occ = run.occlusion if job.occlusion.mode != "none" else None
    shadows = None
    if job.shadow.enabled:
        from walkswap.avatar import load_rig
        from walkswap.shadow import ContactShadow

        rig = load_rig(job.avatar.rig)
        shadows = [ContactShadow(rig, t, options=job.shadow.options()) for t in run.tracks]
    renders = [walker_render_pattern(_output_walker(w, t)) for w, t in enumerate(run.tracks)]
    index = {f: i for i, f in enumerate(run.track.frames)}
    movie = _PreviewStream(run, plate.shape[:2]) if o.preview else None
    try:
        with run.bar("composite", len(frames)) as bar:
            for i, frame in enumerate(frames):
                avatars = []
                for pattern in renders:
                    layers = read_layers(run.path(frame_path(pattern, frame)))
                    avatars.append((np.stack([layers[f"avatar.{c}"] for c in "RGBA"], axis=-1),
                                    layers["avatar.Z"]))
                rgba, depth = merge_by_depth(avatars)
                sh = (merge_shadows([s.render(index[frame]) for s in shadows])
                      if shadows is not None else None)
                comp = composite_frame(plate, rgba, occ, shadow=sh)
                if "exr" in o.formats:
                    ch = pass_layers(
                        composite=comp,
                        cleanplate=plate if "cleanplate" in o.passes else None,
                        matte=final[i] if "matte" in o.passes else None,
                        avatar_rgba=rgba if "avatar" in o.passes else None,
                        avatar_z=depth if "avatar" in o.passes else None,
                        occlusion=(run.occlusion if "occlusion" in o.passes else None),
                        shadow=sh if "shadow" in o.passes else None)
                    if "composite" not in o.passes:
                        for c in "RGBA":
                            del ch[c]
                    if ch:
                        write_layers(run.path(frame_path(PASSES_PATTERN, frame)), ch,
                                     compression=o.compression,
                                     depth_channels_float=o.depth == "float")
                if "png" in o.formats:
                    write_image(run.path(frame_path(COMPOSITE_PATTERN, frame)), comp[..., :3])
                if movie is not None:
                    movie.write(comp)
                bar(i + 1, len(frames))
    except BaseException:
        if movie is not None:
            movie.abort()
        raise
    if movie is not None:
        movie.finish()


# preview (H.264 movie; skipped with a warning where ffmpeg is missing) ---------------
def _preview_when(run) -> bool:
    from walkswap.preview import MISSING_FFMPEG, find_ffmpeg

    if not run.job.output.preview:
        return False
    if find_ffmpeg() is None:
        run.warn(MISSING_FFMPEG)
        return False
    return True


def _preview_settings(run) -> dict:
    # keyed on what the composite's pixels depend on, not on the composite
    # stage's own key: a new EXR compression does not change the movie
    o = run.job.output
    return {"shadow": _section(run.job.shadow),
            "source": "png" if "png" in o.formats else "exr",
            "fps": float(run.track.setup.fps), "encoder": _PREVIEW_SETTINGS}


def _preview_run(run) -> None:
    if run._cache.pop("preview_streamed", False):
        return      # the composite stage has just written it
    _preview_from_files(run, run.frames, float(run.track.setup.fps))


PLATE_NAME = "cleanplate.exr"
OCCLUSION_NAME = "occlusion.png"

#: The stages of ``walkswap run``, in run order.
PIPELINE = (
    Stage("plate", (), _plate_settings, lambda run: [PLATE_NAME], False, _plate_run),
    Stage("matte", ("plate",), _matte_settings,
          lambda run: _frames_of(MATTE_PATTERN, run.frames), True, _matte_run),
    Stage("track", ("matte",), _track_settings, lambda run: ["tracks.json", "tracks.bvh"],
          False, _track_run),
    Stage("refine", ("matte", "track"), lambda run: {},
          lambda run: _frames_of(REFINED_PATTERN, run.frames), True, _refine_run,
          when=lambda run: run.job.matte.refine),
    Stage("qc", ("track",), lambda run: {}, _qc_outputs, True, _qc_run,
          when=lambda run: run.job.output.qc),
    Stage("occlusion", _occlusion_inputs, _occlusion_settings, lambda run: [OCCLUSION_NAME],
          False, _occlusion_run),
    Stage("render", ("track",), _render_settings,
          lambda run: _frames_of(RENDER_PATTERN, run.frames), True, _render_run),
    Stage("composite", _composite_inputs, _composite_settings,
          _composite_outputs, True, _composite_run),
    Stage("preview", ("plate", "occlusion", "render"), _preview_settings,
          lambda run: [PREVIEW_NAME], False, _preview_run, when=_preview_when),
)

#: Every stage in run order (qc only runs when the job asks for it, preview
#: only where ffmpeg is on PATH).
STAGES = tuple(s.name for s in PIPELINE)


def run_job(job, *, force: bool = False, progress: bool = True, log=None) -> dict:
    """Run (or bring up to date) every stage of a job.

    Parameters
    ----------
    job : walkswap.jobfile.Job or str or os.PathLike
        A loaded job, or the job file to load.
    force : bool
        Rerun every stage even where the manifest says it is up to date.
    progress : bool
        Show progress bars (on a terminal) and one line per stage
        (``plate: up to date``, ``track: done (12.3 s)``) through ``log``.
    log : callable, optional
        Receives the per-stage lines; default :func:`walkswap.logs.info`
        (the ``walkswap`` logger at INFO where it is configured, as the
        CLI does, else printed).

    Returns
    -------
    dict
        ``output`` (the folder), ``manifest`` (its path), ``stages``
        (stage -> ``"ran"`` or ``"skipped"``, in run order) and ``files``
        (what -> path or pattern).

    Raises
    ------
    InputError
        Invalid job file, unwritable output folder, bad inputs.
    WalkswapError
        From the stages (PluginError, MatchError, RenderError, ...).
    """
    from walkswap.jobfile import Job, load_job

    if not isinstance(job, Job):
        job = load_job(job)
    out = check_output_folder(job.output.dir, create=True)
    run = _Run(job, force=force, progress=progress, log=log)
    run.frames = list(run.seq.frames)
    for stage in PIPELINE:
        if stage.when(run):
            run.stage(stage.name, stage.key(run), stage.outputs(run),
                      lambda stage=stage: stage.run(run))

    o = job.output
    files = {"cleanplate": run.path(PLATE_NAME), "matte": run.path(MATTE_PATTERN),
             **({"refined_matte": run.path(REFINED_PATTERN)} if job.matte.refine else {}),
             "tracks": run.path("tracks.json"), "bvh": run.path("tracks.bvh"),
             "occlusion": run.path(OCCLUSION_NAME), "render": run.path(RENDER_PATTERN)}
    if "exr" in o.formats:
        files["passes"] = run.path(PASSES_PATTERN)
    if "png" in o.formats:
        files["composite"] = run.path(COMPOSITE_PATTERN)
    if o.qc:
        files["qc"] = run.path(os.path.join("qc", "qc.####.png"))
    if "preview" in run.status:
        files["preview"] = run.path(PREVIEW_NAME)
    ran = [s for s in STAGES if run.status.get(s) == "ran"]
    run.log("everything up to date" if not ran else f"ran {', '.join(ran)}; results in {out}")
    return {"output": out, "manifest": run.manifest_path,
            "stages": {s: run.status[s] for s in STAGES if s in run.status}, "files": files}
