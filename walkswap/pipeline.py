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

import contextlib
import dataclasses
import hashlib
import json
import os
import time

from walkswap import logs
from walkswap.errors import InputError
from walkswap.validate import check_output_folder, plugin_passes

__all__ = ["MANIFEST_NAME", "PIPELINE", "STAGES", "Stage", "Task", "output_files", "run_job",
           "stage_graph", "up_to_date"]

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
    """One pipeline run: the manifest, the stage bookkeeping and the lazy data.

    The manifest on disk is the truth: every update re-reads it and writes
    it back under the manifest lock (:meth:`update_manifest`), so runs of
    other chunks of the same job, on this machine or others sharing the
    folder, are never overwritten.
    """

    def __init__(self, job, *, force, progress, log, report=None):
        self.job = job
        self.force = force
        self.progress = progress
        self.report = report
        if log is None:
            log = logs.info
        # with the walkswap logger configured (the CLI), its levels decide what is shown
        self.log = log if progress or logs.is_configured() else (lambda _text: None)
        self.out = job.output.dir
        self.manifest_path = os.path.join(self.out, MANIFEST_NAME)
        self.manifest = self._read_manifest()
        self.status = {}
        self.keys = {}
        self.absent = set()     # stages the job does not have (their ``when`` is false)
        self.shot_frames = []   # every frame of the shot (set by run_job)
        self.frames = []        # the frames the current stage works on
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

    def lock_path(self, name) -> str:
        return os.path.join(self.out, LOCK_DIR, f"{name}.lock")

    def update_manifest(self, change) -> None:
        """Apply ``change(manifest)`` to the manifest on disk, under its lock."""
        from walkswap.io import atomic_write_text
        from walkswap.io.atomic import remove_stale_temporaries
        from walkswap.io.locks import range_lock

        with range_lock(self.lock_path("manifest")):
            # under the lock no other run is writing it: a temporary is a killed run's
            remove_stale_temporaries([self.manifest_path])
            self.manifest = self._read_manifest()
            change(self.manifest)
            self.manifest["job"] = self.job.path
            atomic_write_text(self.manifest_path, json.dumps(self.manifest, indent=1,
                                                             sort_keys=True) + "\n")

    def clean_manifest_temporaries(self) -> None:
        """Remove a killed run's temporaries of the manifest (under its lock)."""
        from walkswap.io.atomic import remove_stale_temporaries
        from walkswap.io.locks import range_lock

        with range_lock(self.lock_path("manifest")):
            remove_stale_temporaries([self.manifest_path])

    def reload_manifest(self) -> None:
        self.manifest = self._read_manifest()

    def path(self, rel) -> str:
        return os.path.join(self.out, rel)

    silent = False      # no warnings (a check that runs nothing)

    def warn(self, text) -> None:
        """A warning line (standard error, or the walkswap logger), shown with ``-q`` too."""
        if not self.silent:
            logs.warning(text)

    def bar(self, label, total):
        from walkswap.progress import Progress

        if self.report is not None:
            return _Reported(self.report, label, total)
        return Progress(label, total, enabled=None if self.progress else False)

    # -- what is done ---------------------------------------------------------------
    def _exists(self, outputs) -> bool:
        return all(os.path.exists(self.path(o)) for o in outputs)

    def done(self, stage, frames=None) -> bool:
        """Whether ``stage`` is up to date (for ``frames`` of a per-frame stage; default all)."""
        h = self.keys.get(stage.name)
        entry = self.manifest["stages"].get(stage.name)
        if h is None or not isinstance(entry, dict):
            return False
        if not stage.per_frame:
            return entry.get("key") == h and isinstance(entry.get("outputs"), list) \
                and self._exists(entry["outputs"])
        need = set(self.shot_frames if frames is None else frames)
        for rng, rec in (entry.get("chunks") or {}).items():
            if not isinstance(rec, dict) or rec.get("key") != h:
                continue
            a, b = _parse_range(rng)
            covered = {f for f in need if a <= f <= b}
            if covered and isinstance(rec.get("outputs"), list) and self._exists(rec["outputs"]):
                need -= covered
        return not need

    def _remove_stale(self, label, outputs) -> None:
        """Remove a killed run's hidden temporaries of ``outputs`` (their range locked)."""
        from walkswap.io.atomic import remove_stale_temporaries

        stale = remove_stale_temporaries(list(map(self.path, outputs)))
        if stale:
            self.log(f"{label}: removed {len(stale)} temporary file(s) left by a killed run")

    def stage(self, stage, rng=None) -> None:
        """Run ``stage`` for the frames ``rng`` (per-frame stages; None: the shot) unless done.

        The stage's frame range is locked while it runs: another run of the
        same range waits, then finds it done.  The record of a per-frame
        stage is one entry per chunk (``chunks["A-B"]``: key and outputs).
        """
        from walkswap.io.locks import range_lock

        name = stage.name
        shot = self.shot_frames
        rng = (shot[0], shot[-1]) if rng is None or not stage.per_frame else tuple(rng)
        self.frames = [f for f in shot if rng[0] <= f <= rng[1]]
        label = name if self.frames == shot else f"{name} {rng[0]}-{rng[1]}"
        h = self.keys[name]
        outputs = list(stage.outputs(self))
        first, last = rng if stage.per_frame else (None, None)
        if not self.force and self.done(stage, self.frames):
            # a killed run's hidden temporaries of these outputs, unless
            # another run is writing this range now
            with range_lock(self.lock_path(name), first, last, wait=False) as free:
                if free:
                    self._remove_stale(label, outputs)
            self.status[name] = "skipped"
            self.log(f"{label}: up to date")
            return
        with range_lock(self.lock_path(name), first, last,
                        on_wait=lambda: self.log(f"{label}: waiting for another run "
                                                 f"of it to finish")):
            self.reload_manifest()
            if not self.force and self.done(stage, self.frames):
                self.status[name] = "skipped"
                self.log(f"{label}: up to date (done by another run)")
                return
            self._remove_stale(label, outputs)
            # Forget the old record first: a stage killed half-way must not
            # look finished when its old key comes back.
            self.update_manifest(lambda m: _forget(m, stage, rng))
            t0 = time.monotonic()
            stage.run(self)
            seconds = time.monotonic() - t0
            record = {"key": h, "outputs": outputs, "seconds": round(seconds, 3),
                      "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
            self.update_manifest(lambda m: _record(m, stage, rng, record))
        self.status[name] = "ran"
        self.log(f"{label}: done ({seconds:.1f} s)")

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
        return self.cached("seq", lambda: open_sequence(
            inp.spec, frames=frames, allow_gaps=inp.allow_gaps, colorspace=inp.colorspace,
            working=self.working))

    @property
    def working(self):
        """The working space, None for the default (scene-linear Rec.709)."""
        from walkswap.io.colour_management import is_default

        working = self.job.color.working
        return None if is_default(working) else working

    @property
    def plate(self):
        from walkswap.io import read_rgb

        # Always the plate as stored (half float), so a rerun of a later
        # stage sees the same plate as a first run.
        return self.cached("plate", lambda: read_rgb(self.path("cleanplate.exr"),
                                                     working=self.working))

    @property
    def plate_full(self):
        """The plate over the shot's full window (its overscan, where it has one)."""
        from walkswap.io import read_rgb

        if self.seq.full_window == self.seq.windows[1]:
            return self.plate
        return self.cached("plate_full", lambda: read_rgb(self.path("cleanplate.exr"),
                                                          window=self.seq.full_window))

    def frame_attributes(self, frame, tracks=None) -> dict:
        """The EXR header attributes of one output frame (docs/compositing.md)."""
        import numpy as np

        from walkswap.io.exrmeta import frame_attributes, read_timecode

        tracks = self.tracks if tracks is None else tracks
        first = tracks[0]
        seq = self.seq
        timecode = None
        # the input's own time code (EXR, DPX), where its first frame has one
        if not seq.is_movie and self.cached("input_timecode",
                                            lambda: read_timecode(seq.path(seq.frames[0]))):
            timecode = read_timecode(seq.path(frame))
        return frame_attributes(frame, fps=first.setup.fps, camera=first.setup.camera,
                                display=seq.windows[1][2:], timecode=timecode,
                                walkers=[(t, int(np.searchsorted(t.frames, int(frame))))
                                         for t in tracks])

    def _matte_source(self, frames, refined):
        """(cache key, shot sequence of ``frames``, matte path) of the mattes wanted."""
        from walkswap.io.sequence import FrameSequence

        pattern = REFINED_PATTERN if refined else MATTE_PATTERN
        frames = tuple(self.shot_frames if frames is None else frames)
        seq = self.seq if frames == tuple(self.seq.frames) else \
            FrameSequence(pattern=self.seq.pattern, frames=frames, is_movie=self.seq.is_movie)
        return ("mattes", pattern, frames), seq, self.path(pattern)

    def mattes_of(self, frames=None, *, refined=False):
        """The mattes (or the refined ones) of ``frames`` (default the shot), (N, H, W) bool."""
        from walkswap.matte import read_mattes

        key, seq, path = self._matte_source(frames, refined)
        return self.cached(key, lambda: read_mattes(seq, path))

    def stream_mattes(self, frames=None, *, refined=False):
        """:meth:`mattes_of`, one frame at a time: from the run's cache where it holds
        them, else read as they are used (a long 4K shot's mattes are gigabytes)."""
        from walkswap.matte import stream_mattes

        key, seq, path = self._matte_source(frames, refined)
        if key in self._cache:
            return iter(self._cache[key])
        return stream_mattes(seq, path)

    def forget_mattes(self, *, refined=False) -> None:
        pattern = REFINED_PATTERN if refined else MATTE_PATTERN
        for key in [k for k in self._cache if isinstance(k, tuple) and k[:2] == ("mattes",
                                                                                 pattern)]:
            del self._cache[key]

    @property
    def mattes(self):
        return self.mattes_of()

    @property
    def chunk_seq(self):
        """The shot's frames this stage works on (:attr:`frames`), as a sequence."""
        from walkswap.io.sequence import FrameSequence

        if self.frames == list(self.seq.frames):
            return self.seq
        return FrameSequence(pattern=self.seq.pattern, frames=self.frames,
                             is_movie=self.seq.is_movie, colorspace=self.seq.colorspace,
                             working=self.seq.working)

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


LOCK_DIR = ".walkswap-locks"


class _Reported:
    """A progress callback that hands ``(label, done, total)`` to ``report`` (no bar)."""

    def __init__(self, report, label, total):
        self.report, self.label, self.total = report, label, total

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None

    def __call__(self, done, total=None) -> None:
        if total is not None:
            self.total = total
        self.report(self.label, done, self.total)


def _parse_range(text) -> tuple:
    a, _, b = str(text).partition("-")
    return int(a), int(b or a)


def _range_text(rng) -> str:
    return f"{rng[0]}-{rng[1]}"


def _forget(manifest, stage, rng) -> None:
    """Drop the records that running ``stage`` over ``rng`` makes stale."""
    stages = manifest["stages"]
    if not stage.per_frame:
        stages.pop(stage.name, None)
        return
    entry = stages.get(stage.name)
    if not isinstance(entry, dict):
        stages.pop(stage.name, None)
        return
    chunks = entry.get("chunks") if isinstance(entry.get("chunks"), dict) else {}
    for text in list(chunks):
        a, b = _parse_range(text)
        if a <= rng[1] and b >= rng[0]:
            del chunks[text]
    stages[stage.name] = _summary(chunks)


def _record(manifest, stage, rng, record) -> None:
    stages = manifest["stages"]
    if not stage.per_frame:
        stages[stage.name] = record
        return
    entry = stages.get(stage.name)
    chunks = entry.get("chunks") if isinstance(entry, dict) and \
        isinstance(entry.get("chunks"), dict) else {}
    chunks[_range_text(rng)] = record
    stages[stage.name] = _summary(chunks)


def _summary(chunks) -> dict:
    """A per-frame stage's record: its chunks, and their key and outputs where all agree."""
    order = sorted(chunks, key=lambda t: _parse_range(t))
    keys = {chunks[t].get("key") for t in order}
    entry = {"chunks": {t: chunks[t] for t in order},
             "outputs": [o for t in order for o in chunks[t].get("outputs", [])]}
    if len(keys) == 1:
        entry["key"] = keys.pop()
    return entry


def walker_file(stem, walker, ext) -> str:
    """The output of walker ``walker``: ``tracks.json`` for 1, ``tracks.w2.json`` for 2."""
    return f"{stem}{ext}" if walker == 1 else f"{stem}.w{int(walker)}{ext}"


def _rows(track, frames) -> list:
    """The rows of ``track`` of plate frames ``frames``."""
    row = {int(f): i for i, f in enumerate(track.frames)}
    return [row[f] for f in frames]


#: Frames a walker's body is carried over to a neighbouring frame its fit
#: left out, as the seed of the composite's cleanup matte.
_SEED_REACH = 5
#: The seed bodies are drawn at this scale: they only have to touch the matte.
_SEED_SCALE = 0.25


def _border_boxes(tracks, frames, fps: float) -> list:
    """For each of ``frames``, where a replaced walker comes in or goes out.

    In the second before a track's first fitted frame, the box of that
    frame's fitted body grown by its height on every side; in the second
    after its last, the same of the last.  The cleanup matte takes what
    differs from the plate at the picture's border inside these boxes,
    matte or not (the walker not fitted yet, or no more).
    """
    import numpy as np

    from walkswap.match.track import model_silhouettes

    reach = max(1, int(round(fps)))
    out = [[] for _ in frames]
    for t in tracks:
        fitted = np.flatnonzero(t.fitted)
        if not fitted.size:
            continue
        ends = (int(fitted[0]), int(fitted[-1]))
        boxes = []
        for body in model_silhouettes(t, rows=list(ends), scale=_SEED_SCALE):
            ys, xs = np.nonzero(body)
            if ys.size == 0:
                boxes.append(None)
                continue
            tall = int(ys.max() - ys.min() + 1)
            boxes.append((int(xs.min()) - tall, int(ys.min()) - tall,
                          int(xs.max()) + 1 + tall, int(ys.max()) + 1 + tall))
        first, last = int(t.frames[ends[0]]), int(t.frames[ends[1]])
        for k, f in enumerate(frames):
            f = int(f)
            if first - reach <= f < first and boxes[0] is not None:
                out[k].append(boxes[0])
            if last < f <= last + reach and boxes[1] is not None:
                out[k].append(boxes[1])
    return out


def _body_seeds(track, frames):
    """The fitted body's silhouette in each of ``frames``, for the cleanup matte.

    A frame the fit left out between fitted ones takes the nearest fitted
    frame's body within :data:`_SEED_REACH` frames (the walker has hardly
    moved: the seed only has to touch its matte); farther away, and before
    the first fitted frame or after the last (where another walker may be
    by then: :func:`_border_boxes` covers the walker coming in and going
    out), it is empty.
    """
    import numpy as np

    from walkswap.match.track import model_silhouettes

    fitted = track.fitted
    good = np.flatnonzero(fitted)
    rows = []
    for r in _rows(track, frames):
        if not fitted[r] and good.size and good[0] < r < good[-1]:
            near = int(good[np.argmin(np.abs(good - r))])
            r = near if abs(near - r) <= _SEED_REACH else r
        rows.append(r)
    return model_silhouettes(track, rows=rows, scale=_SEED_SCALE)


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
        colour = self.run.job.colour
        if self.half:
            if not colour.is_default:
                from walkswap.io.colour_management import convert

                rgb = convert(rgb, colour.working, colour.exr_colorspace)
            rgb = rgb.astype(np.float16).astype(np.float32)
        if not colour.is_default:
            rgb = _display_codes(self.run, rgb, colour.exr_colorspace if self.half
                                 else colour.working)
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


def _display_codes(run, rgb, src):
    """Colour-managed 8-bit codes of ``rgb`` (in ``src``) as the composite PNG holds them."""
    from walkswap.io.colour_management import encode_codes

    o = run.job.output
    return encode_codes(rgb, src, display=o.display, view=o.view, bits=8)


def _png_key(store, path):
    # the key the decode cache gives an 8-bit RGB file's codes when a stage reads it
    return store.key(path, 0, 0, 3, 8) if store is not None else None


def _write_composite_png(path, codes) -> None:
    """The composite PNG, its codes kept in the run's decode cache for the preview."""
    from walkswap.io import decode_cache
    from walkswap.io.images import write_srgb_png

    write_srgb_png(path, codes)
    store = decode_cache.current()
    key = _png_key(store, path)
    if key is not None:
        store.save(key, codes)


def _read_png_codes(path, shape=None):
    """An 8-bit RGB PNG's codes, (H, W, 3) uint8 (no decoding to linear and back).

    From the run's decode cache where the composite stage left them there
    (``shape``: the frame's (H, W)), else decoded.
    """
    import cv2
    import numpy as np

    from walkswap.errors import SequenceError
    from walkswap.io import decode_cache

    store = decode_cache.current()
    key = _png_key(store, path) if shape is not None else None
    if key is not None:
        codes = store.load(key, (*shape, 3), np.uint8)
        if codes is not None:
            return codes
    bgr = cv2.imread(os.fspath(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise SequenceError("cannot read the composite frame", path=path)
    return bgr[..., ::-1]


def _preview_from_files(run, frames, fps) -> None:
    """Encode the preview from the composite frames on disk (PNG, else the passes EXR)."""
    import numpy as np

    from walkswap.io import frame_path, read_layers
    from walkswap.preview import PreviewWriter

    from walkswap.io.prefetch import read_ahead

    use_png = "png" in run.job.output.formats
    h, w = run.plate.shape[:2]

    def read(frame):
        if use_png:
            return _read_png_codes(run.path(frame_path(COMPOSITE_PATTERN, frame)), (h, w))
        layers = read_layers(run.path(frame_path(PASSES_PATTERN, frame)))
        rgb = np.stack([layers[c] for c in "RGB"], axis=-1)
        if not run.job.colour.is_default:
            rgb = _display_codes(run, rgb, run.job.colour.exr_colorspace)
        return rgb

    try:
        with run.bar("preview", len(frames)) as bar, \
                PreviewWriter(run.path(PREVIEW_NAME), width=w, height=h, fps=fps,
                              **_PREVIEW_SETTINGS) as movie:
            # the next frames decoded on threads while ffmpeg encodes this one
            for done, rgb in enumerate(read_ahead(read, frames), 1):
                movie.write(rgb)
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
        source = [_fingerprint(seq.path(f))[1:] + [f] for f in run.shot_frames]
    inp = _section(job.input)
    if inp.get("colorspace") is None:     # keys of jobs without colour settings unchanged
        inp.pop("colorspace", None)
    return {"input": inp, "frames": run.shot_frames, "source": source,
            "background": _section(job.background), **_colour_key(run, "exr")}


def _colour_key(run, *parts) -> dict:
    """The colour settings a stage's pixels depend on; {} where they are the defaults."""
    colour = run.job.colour
    if colour.is_default:
        return {}
    from walkswap.io.colour_management import config_label, get_config

    key = {"working": colour.working, "config": [config_label(), get_config().getCacheID()]}
    if "exr" in parts:
        key["exr"] = colour.exr_colorspace
    if "display" in parts:
        key["display"] = [colour.display, colour.view]
    return {"color": key}


PARTIAL_DIR = "partials"


def _partial_name(rng) -> str:
    return os.path.join(PARTIAL_DIR, f"plate.{rng[0]}-{rng[1]}.npz")


def _plate_tiling(run):
    """The plate partials (range, file) with the current key that tile the shot, or None."""
    h = run.keys["plate"]
    records = ((run.manifest.get("partials") or {}).get("plate") or {})
    shot = run.shot_frames
    pos = {f: i for i, f in enumerate(shot)}
    usable = {}
    for text, rec in records.items():
        if not isinstance(rec, dict) or rec.get("key") != h:
            continue
        a, b = _parse_range(text)
        covered = [f for f in shot if a <= f <= b]
        if covered and rec.get("frames") == len(covered) and os.path.exists(run.path(rec["file"])):
            usable.setdefault(pos[covered[0]], ((a, b), rec["file"], pos[covered[-1]]))
    tiles, i = [], 0
    while i < len(shot):
        if i not in usable:
            return None
        rng, file, end = usable[i]
        tiles.append((rng, file))
        i = end + 1
    return tiles


def _plate_run(run) -> None:
    from walkswap.background import write_plate
    from walkswap.plugins import load_plugin

    job, seq = run.job, run.seq
    tiles = _plate_tiling(run)
    passes = plugin_passes(load_plugin("background", job.background.model))
    if tiles:
        run.log(f"plate: merging {len(tiles)} partial(s)"
                + (f"; the model's pass 2 to {passes} run over the shot" if passes > 1 else ""))
    with run.bar("plate", passes * len(seq)) as bar:
        write_plate(seq, run.path(PLATE_NAME), model=job.background.model,
                   options=job.background.options, progress=bar,
                   colorspace=job.output.colorspace, overscan=True,
                   partials=None if not tiles else [run.path(f) for _r, f in tiles])
    run._cache.pop("plate", None)
    run._cache.pop("plate_full", None)
    if tiles:
        # merged into the plate: the partials are spent (another key needs new ones)
        def drop(m):
            for rng, file in tiles:
                ((m.get("partials") or {}).get("plate") or {}).pop(_range_text(rng), None)
                with contextlib.suppress(OSError):
                    os.remove(run.path(file))
        run.update_manifest(drop)
        with contextlib.suppress(OSError):
            os.rmdir(run.path(PARTIAL_DIR))
    from walkswap.background.base import few_frames_warning

    warning = few_frames_warning(len(seq))
    if warning:
        run.log(warning)


def _plate_partial(run, rng) -> None:
    """``walkswap run JOB --stage plate --frames A-B``: the chunk's partial statistics."""
    from walkswap.background import write_plate_partial
    from walkswap.io.locks import range_lock

    stage = _STAGE["plate"]
    run.frames = [f for f in run.shot_frames if rng[0] <= f <= rng[1]]
    label = f"plate {rng[0]}-{rng[1]} (partial)"
    h = run.keys["plate"]
    text = _range_text(rng)

    def recorded() -> bool:
        rec = ((run.manifest.get("partials") or {}).get("plate") or {}).get(text)
        return isinstance(rec, dict) and rec.get("key") == h \
            and os.path.exists(run.path(rec.get("file", "")))

    if not run.force and (run.done(stage) or recorded()):
        run.status["plate"] = "skipped"
        run.log(f"{label}: up to date")
        return
    with range_lock(run.lock_path("plate"), rng[0], rng[1],
                    on_wait=lambda: run.log(f"{label}: waiting for another run of it")):
        run.reload_manifest()
        if not run.force and (run.done(stage) or recorded()):
            run.status["plate"] = "skipped"
            run.log(f"{label}: up to date (done by another run)")
            return
        job = run.job
        t0 = time.monotonic()
        with run.bar("plate", len(run.frames)) as bar:
            wrote = write_plate_partial(run.chunk_seq, run.path(_partial_name(rng)),
                                        model=job.background.model,
                                        options=job.background.options, progress=bar,
                                        overscan=True)
        seconds = time.monotonic() - t0
        if not wrote:
            run.status["plate"] = "skipped"
            run.log(f"{label}: background model {job.background.model!r} has no partial "
                    f"statistics; its plate is computed whole by `--stage plate`")
            return
        record = {"key": h, "file": _partial_name(rng), "frames": len(run.frames),
                  "seconds": round(seconds, 3),
                  "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        run.update_manifest(lambda m: m.setdefault("partials", {}).setdefault(
            "plate", {}).__setitem__(text, record))
    run.status["plate"] = "ran"
    run.log(f"{label}: done ({seconds:.1f} s)")


# matte ------------------------------------------------------------------------------
def _matte_settings(run) -> dict:
    # refining comes after the track: its own stage, not this one's key
    return {"matte": {k: v for k, v in _section(run.job.matte).items() if k != "refine"}}


def _matte_run(run) -> None:
    from walkswap.matte import read_noise, write_mattes

    os.makedirs(run.path("matte"), exist_ok=True)
    with run.bar("matte", len(run.frames)) as bar:
        write_mattes(run.seq, run.plate, run.path(MATTE_PATTERN),
                     options=run.job.matte.options(),
                     noise=read_noise(run.path(PLATE_NAME), run.plate.shape),
                     frames=run.frames, progress=bar)
    run.forget_mattes()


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
    mattes = run.stream_mattes(run.frames)
    models = [model_silhouettes(t, rows=_rows(t, run.frames)) for t in run.tracks]
    with run.bar("refine", len(run.frames)) as bar:
        for i, ((frame, image), matte, *bodies) in enumerate(zip(run.chunk_seq, mattes,
                                                                   *models)):
            refined = refine_matte(image, matte, np.logical_or.reduce(bodies))
            write_image(run.path(frame_path(REFINED_PATTERN, frame)),
                        refined.astype(np.float32), bit_depth=8)
            bar(i + 1, len(run.frames))
    run.forget_mattes(refined=True)


# qc ---------------------------------------------------------------------------------
def _qc_params(run) -> bool:
    # the whole track's plot: written by the chunk that holds the shot's first frame
    return run.shot_frames[0] in run.frames


def _qc_outputs(run) -> list:
    return [os.path.join("qc", f"qc.{f:04d}.png") for f in run.frames] \
        + ([os.path.join("qc", "params.png")] if _qc_params(run) else [])


def _qc_run(run) -> None:
    from walkswap.qc import write_track_qc

    write_track_qc(run.path("qc"), run.seq, run.track, run.mattes_of(run.frames),
                   frames=run.frames, params=_qc_params(run))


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
        # Frame by frame: the models' union and the matte of one frame at a time.
        models = [model_silhouettes(t) for t in run.tracks]
        union = (np.logical_or.reduce(per_frame) for per_frame in zip(*models))
        mask = estimate_occlusion(run.plate, run.stream_mattes(), union)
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
                            progress=lambda done, _total, w=w: bar(w * n + done, n * len(tracks)),
                            attributes=lambda f, t=track: run.frame_attributes(f, [t]),
                            display_origin=run.seq.windows[1][:2])


# composite --------------------------------------------------------------------------
def _composite_inputs(run) -> tuple:
    refine = ("refine",) if run.job.matte.refine else ()
    return ("plate", "matte") + refine + ("occlusion", "render")


def _composite_settings(run) -> dict:
    o = run.job.output
    return {"shadow": _section(run.job.shadow),
            "output": {"passes": o.passes, "formats": o.formats, "compression": o.compression,
                       "depth": o.depth, "over": o.over}, **_colour_key(run, "exr", "display")}


def _composite_outputs(run) -> list:
    o = run.job.output
    files = []
    if "exr" in o.formats:
        files += _frames_of(PASSES_PATTERN, run.frames)
    if "png" in o.formats:
        files += _frames_of(COMPOSITE_PATTERN, run.frames)
    return files


class _Writer:
    """File writes on a thread of their own, in order, at most ``depth`` behind.

    The composite of the next frame is computed while the last one's passes
    and PNG are compressed and written (the writers release the GIL); a
    write's error is raised by the next :meth:`submit` or by :meth:`finish`.
    """

    def __init__(self, depth: int = 2):
        import collections
        from concurrent.futures import ThreadPoolExecutor

        self.pool = ThreadPoolExecutor(1, thread_name_prefix="walkswap-write")
        self.pending = collections.deque()
        self.depth = depth

    def submit(self, fn, *args, **kwargs) -> None:
        while len(self.pending) >= self.depth:
            self.pending.popleft().result()
        self.pending.append(self.pool.submit(fn, *args, **kwargs))

    def finish(self) -> None:
        """Wait for every write; raise the first one's error."""
        try:
            while self.pending:
                self.pending.popleft().result()
        finally:
            self.pool.shutdown(wait=True)

    def abort(self) -> None:
        """Drop the writes not started; wait for the one running (it is atomic)."""
        for fut in self.pending:
            fut.cancel()
        self.pending.clear()
        self.pool.shutdown(wait=True)


def _as_render_file(rgba):
    """The avatar's RGBA as the render EXR stores it (half), as float32 again.

    The composite of a job without render files is that of one with them,
    bit for bit: the same avatar, rounded as the file would round it
    (depth is stored as float: unchanged).
    """
    import numpy as np

    from walkswap.io.images import _from_half, _to_half

    h, w, c = rgba.shape
    return _from_half(_to_half(np.ascontiguousarray(rgba).reshape(h, w * c))).reshape(h, w, c)


def _composite_run(run) -> None:
    import numpy as np

    from walkswap.cleanup import (
        GAIN_ATTRIBUTE,
        background_frame,
        cleanup_matte,
        gain_text,
        plate_gain,
    )
    from walkswap.composite import (
        composite_frame,
        merge_by_depth,
        merge_shadows,
        pass_layers,
        to_window,
    )
    from walkswap.io import frame_path, read_layers, write_image, write_layers
    from walkswap.io.color import linear_to_srgb_codes
    job, frames = run.job, run.frames
    o = job.output
    working = run.working
    if working is not None:
        from walkswap.io.color import LINEAR_COLORSPACE
        from walkswap.io.colour_management import convert
    for sub in ("passes", "composite"):
        if (sub == "passes" and "exr" in o.formats) or (sub == "composite"
                                                       and "png" in o.formats):
            os.makedirs(run.path(sub), exist_ok=True)
    plate = run.plate
    # over the shot's own frames: only the walker's region comes from the clean plate
    live = o.over == "plate"
    # the final mattes read as the frames go (a long 4K shot's would be gigabytes)
    final = run.stream_mattes(frames, refined=bool(job.matte.refine)) \
        if live or ("matte" in o.passes and "exr" in o.formats) else None
    occ = run.occlusion if job.occlusion.mode != "none" else None
    shadows = None
    if job.shadow.enabled:
        from walkswap.avatar import load_rig
        from walkswap.shadow import ContactShadow

        rig = load_rig(job.avatar.rig)
        shadows = [ContactShadow(rig, t, options=job.shadow.options()) for t in run.tracks]
    if "render" in run.absent:
        # no render files: the avatar is drawn here, frame by frame
        from walkswap.avatar import AvatarRenderer, load_rig

        rig = load_rig(job.avatar.rig) if shadows is None else rig
        renderers = [(AvatarRenderer(rig, t), {int(f): r for r, f in enumerate(t.frames)})
                     for t in run.tracks]
        renders = None
    else:
        renders = [walker_render_pattern(_output_walker(w, t))
                   for w, t in enumerate(run.tracks)]
    index = {f: i for i, f in enumerate(run.track.frames)}
    # the movie is fed while compositing only when this run composites every frame
    movie = _PreviewStream(run, plate.shape[:2]) \
        if o.preview and frames == run.shot_frames else None
    # the passes keep the input's windows: its overscan is the clean plate's
    window, display = run.seq.full_window, run.seq.windows[1]
    full = run.plate_full if "exr" in o.formats else None
    overscan = window != display and "exr" in o.formats
    # the shot's frames, over the full window where the passes keep an overscan
    shot_frames = None
    if live:
        chunk = run.chunk_seq
        shot_frames = chunk.iter_full() if overscan else iter(chunk)
        bodies = [_body_seeds(t, frames) for t in run.tracks]
        at_border = _border_boxes(run.tracks, frames, float(run.track.setup.fps))
        wx, wy, _ww, _wh = window
        dx, dy, dw, dh = display
        inner = (slice(dy - wy, dy - wy + dh), slice(dx - wx, dx - wx + dw))
    # the PNG's sRGB codes encoded once, for the PNG and the movie, where no
    # colour management changes them
    png_codes = "png" in o.formats and job.colour.is_default
    writer = _Writer()
    try:
        with run.bar("composite", len(frames)) as bar:
            for i, frame in enumerate(frames):
                matte = next(final) if final is not None else None
                avatars = []
                if renders is None:
                    for renderer, rows in renderers:
                        rgba, z = renderer.render(rows[int(frame)])
                        avatars.append((_as_render_file(rgba), z))
                for pattern in renders or ():
                    layers = read_layers(run.path(frame_path(pattern, frame)))
                    avatars.append((np.stack([layers[c] for c in "RGBA"], axis=-1),
                                    layers["depth.Z"]))
                rgba, depth = merge_by_depth(avatars)
                if working is not None:
                    # the avatar is rendered in scene-linear Rec.709 (its file's tag)
                    rgba = rgba.copy()
                    rgba[..., :3] = convert(rgba[..., :3], LINEAR_COLORSPACE, working)
                sh = (merge_shadows([s.render(index[frame]) for s in shadows])
                      if shadows is not None else None)
                cleanup = gain = None
                background = plate
                if live:
                    read_frame, image = next(shot_frames)
                    if read_frame != frame:  # pragma: no cover - one list drives both
                        raise RuntimeError(f"composite: frame {read_frame} read for {frame}")
                    live_full = image
                    if overscan:
                        image = image[inner]
                    body = np.logical_or.reduce([next(b) for b in bodies]) if bodies else None
                    cleanup = cleanup_matte(image, plate, matte, body, border=at_border[i])
                    gain = plate_gain(image, plate, cleanup)
                    background = background_frame(image, plate, cleanup, gain)
                comp = composite_frame(background, rgba, occ, shadow=sh)
                if "exr" in o.formats:
                    if "cleanup" not in o.passes:
                        cleanup_pass = None
                    elif cleanup is not None:
                        cleanup_pass = cleanup
                    else:   # none to clean up, or the clean plate everywhere
                        cleanup_pass = np.full(plate.shape[:2], 0.0 if live else 1.0,
                                               np.float32)
                    ch = pass_layers(
                        composite=comp,
                        cleanplate=plate if "cleanplate" in o.passes else None,
                        cleanup=cleanup_pass,
                        matte=matte if "matte" in o.passes else None,
                        avatar_rgba=rgba if "avatar" in o.passes else None,
                        avatar_z=depth if "avatar" in o.passes else None,
                        occlusion=(run.occlusion if "occlusion" in o.passes else None),
                        shadow=sh if "shadow" in o.passes else None)
                    if "composite" not in o.passes:
                        for c in "RGBA":
                            del ch[c]
                    for name in ch if window != display else ():
                        outside = None
                        if name in ("R", "G", "B") and live:
                            outside = live_full[..., "RGB".index(name)]
                        elif name in ("R", "G", "B") or name.startswith("cleanplate."):
                            outside = full[..., "RGB".index(name[-1])]
                        fill = {"A": 1.0, "depth.Z": np.inf,
                                "cleanup.A": 0.0 if live else 1.0}.get(name, 0.0)
                        ch[name] = to_window(ch[name], window, display, outside=outside,
                                             fill=fill)
                    if ch:
                        attributes = run.frame_attributes(frame)
                        if gain is not None:
                            # the clean plate's exposure match under cleanup.A
                            attributes[GAIN_ATTRIBUTE] = gain_text(gain)
                        writer.submit(write_layers, run.path(frame_path(PASSES_PATTERN, frame)),
                                      ch, compression=o.compression,
                                      depth_channels_float=o.depth == "float",
                                      colorspace=o.colorspace, working=job.color.working,
                                      origin=window[:2], display_window=display,
                                      attributes=attributes)
                codes = None
                if png_codes:
                    codes = linear_to_srgb_codes(comp[..., :3], 8)
                    writer.submit(_write_composite_png,
                                  run.path(frame_path(COMPOSITE_PATTERN, frame)), codes)
                elif "png" in o.formats:
                    writer.submit(write_image, run.path(frame_path(COMPOSITE_PATTERN, frame)),
                                  comp[..., :3], working=working, display=o.display,
                                  view=o.view)
                if movie is not None:
                    movie.write(comp if codes is None else codes)
                bar(i + 1, len(frames))
            writer.finish()
    except BaseException:
        writer.abort()
        if movie is not None:
            movie.abort()
        raise
    finally:
        if shot_frames is not None:
            shot_frames.close()     # its read-ahead threads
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


def _preview_inputs(run) -> tuple:
    # the composite's pixels: with output.over: plate the cleanup matte
    # follows the (refined) matte too
    live = ("matte",) + (("refine",) if run.job.matte.refine else ()) \
        if run.job.output.over == "plate" else ()
    return ("plate",) + live + ("occlusion", "render")


def _preview_settings(run) -> dict:
    # keyed on what the composite's pixels depend on, not on the composite
    # stage's own key: a new EXR compression does not change the movie
    o = run.job.output
    return {"shadow": _section(run.job.shadow), "over": o.over,
            "source": "png" if "png" in o.formats else "exr",
            "fps": float(run.track.setup.fps), "encoder": _PREVIEW_SETTINGS,
            **_colour_key(run, "exr", "display")}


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
          lambda run: _frames_of(RENDER_PATTERN, run.frames), True, _render_run,
          when=lambda run: run.job.output.render),
    Stage("composite", _composite_inputs, _composite_settings,
          _composite_outputs, True, _composite_run),
    Stage("preview", _preview_inputs, _preview_settings,
          lambda run: [PREVIEW_NAME], False, _preview_run, when=_preview_when),
)

#: Every stage in run order (qc and render only run when the job asks for
#: them, preview only where ffmpeg is on PATH).
STAGES = tuple(s.name for s in PIPELINE)


_STAGE = {s.name: s for s in PIPELINE}

#: Stages whose key is computed where the job does not have them: the
#: render's is the avatar's, which the composite and the preview hold
#: whether the avatar is drawn into render files or in the composite.
_KEYED_WHEN_ABSENT = ("render",)


def _check_selection(stages, frames) -> tuple:
    """The stages asked for (in run order) and the frame range, checked."""
    if stages is not None:
        if isinstance(stages, str):
            stages = [stages]
        names = [str(n) for n in stages]
        unknown = [n for n in names if n not in _STAGE]
        if unknown:
            raise InputError(f"unknown stage {unknown[0]!r} (stages: {', '.join(STAGES)})")
        stages = [n for n in STAGES if n in names]
    if frames is not None:
        try:
            a, b = (int(v) for v in frames)
        except (TypeError, ValueError):
            raise InputError(f"frames: expected (first, last), got {frames!r}") from None
        if b < a:
            raise InputError(f"frames {a}-{b}: the last frame is before the first")
        frames = (a, b)
        if stages is None:
            raise InputError("a frame range needs the stages it is for (--stage NAME)")
        whole = [n for n in stages if n != "plate" and not _STAGE[n].per_frame]
        if whole:
            raise InputError(f"stage {whole[0]!r} works on the whole shot: run it without "
                             f"--frames")
    return stages, frames


def run_job(job, *, stages=None, frames=None, force: bool = False, progress: bool = True,
            log=None, report=None, decode_cache=None) -> dict:
    """Run (or bring up to date) the stages of a job, or some of them for some frames.

    Parameters
    ----------
    job : walkswap.jobfile.Job or str or os.PathLike
        A loaded job, or the job file to load.
    stages : sequence of str, optional
        Only these stages (run in pipeline order); their upstream stages
        must be done already.  Default: every stage, each brought up to date.
    frames : (int, int), optional
        First and last frame, inclusive: the per-frame stages of ``stages``
        work on the shot's frames in that range only (a chunk, see
        docs/farm.md); ``plate`` writes the range's partial statistics,
        which a later ``stages=["plate"]`` merges.  Needs ``stages``.
    force : bool
        Rerun the stages even where the manifest says they are up to date.
    progress : bool
        Show progress bars (on a terminal) and one line per stage
        (``plate: up to date``, ``track: done (12.3 s)``) through ``log``.
    log : callable, optional
        Receives the per-stage lines; default :func:`walkswap.logs.info`
        (the ``walkswap`` logger at INFO where it is configured, as the
        CLI does, else printed).
    report : callable, optional
        ``report(label, done, total)`` as a stage's work is done (``total``
        None where unknown), in place of the progress bars (the
        ``--jobs`` workers report to their parent so).
    decode_cache : str, optional
        The folder of the run's decoded frames (:mod:`walkswap.io.decode_cache`)
        the stages read the shot through: the ``--jobs`` workers get their
        parent's.  A whole run (``stages`` None) picks its own, as the job's
        ``run.decode_cache`` says, and removes it when it has finished.

    Returns
    -------
    dict
        ``output`` (the folder), ``manifest`` (its path), ``stages``
        (stage -> ``"ran"`` or ``"skipped"``, in run order) and ``files``
        (what -> path or pattern).

    Raises
    ------
    InputError
        Invalid job file, unwritable output folder, bad inputs; unknown
        stage or bad range; an upstream stage not done (naming it).
    WalkswapError
        From the stages (PluginError, MatchError, RenderError, ...).
    """
    from walkswap.jobfile import Job, load_job

    if not isinstance(job, Job):
        job = load_job(job)
    selected, frames = _check_selection(stages, frames)
    out = check_output_folder(job.output.dir, create=True)
    run = _Run(job, force=force, progress=progress, log=log, report=report)
    run.frames = run.shot_frames = list(run.seq.frames)
    run.clean_manifest_temporaries()
    if frames is not None and not any(frames[0] <= f <= frames[1] for f in run.shot_frames):
        raise InputError(f"frames {frames[0]}-{frames[1]}: none of the shot's frames "
                         f"({run.shot_frames[0]}-{run.shot_frames[-1]}) are in it",
                         path=job.input.spec)
    last = None if selected is None else selected[-1]
    from walkswap.io import decode_cache as dc

    own_cache = selected is None and decode_cache is None
    if own_cache:
        decode_cache = dc.folder_for(out, run.seq, job.run.decode_cache)
    with dc.active(decode_cache):
        for stage in PIPELINE:
            if not _key_stage(run, stage):
                if selected is not None and stage.name in selected:
                    run.log(f"{stage.name}: not part of this job")
                continue
            if selected is not None and stage.name in selected:
                _check_upstream(run, stage, selected, frames)
            if selected is None:
                run.stage(stage)
            elif stage.name in selected:
                if stage.name == "plate" and frames is not None:
                    _plate_partial(run, frames)
                else:
                    run.stage(stage, frames if stage.per_frame else None)
            if stage.name == last:
                break
    if own_cache:
        dc.remove(out)
    run.frames = run.shot_frames
    files = output_files(job, preview="preview" in run.status)
    ran = [s for s in STAGES if run.status.get(s) == "ran"]
    if selected is None or not ran:
        run.log("everything up to date" if not ran else
                f"ran {', '.join(ran)}; results in {out}")
    return {"output": out, "manifest": run.manifest_path,
            "stages": {s: run.status[s] for s in STAGES if s in run.status}, "files": files}


def output_files(job, *, preview: bool) -> dict:
    """What a run of ``job`` writes: what -> path or pattern (``run_job``'s ``files``)."""
    o = job.output

    def path(rel):
        return os.path.join(o.dir, rel)

    files = {"cleanplate": path(PLATE_NAME), "matte": path(MATTE_PATTERN),
             **({"refined_matte": path(REFINED_PATTERN)} if job.matte.refine else {}),
             "tracks": path("tracks.json"), "bvh": path("tracks.bvh"),
             "occlusion": path(OCCLUSION_NAME)}
    if o.render:
        files["render"] = path(RENDER_PATTERN)
    if "exr" in o.formats:
        files["passes"] = path(PASSES_PATTERN)
    if "png" in o.formats:
        files["composite"] = path(COMPOSITE_PATTERN)
    if o.qc:
        files["qc"] = path(os.path.join("qc", "qc.####.png"))
    if preview:
        files["preview"] = path(PREVIEW_NAME)
    return files


def up_to_date(job) -> bool:
    """Whether every stage of ``job`` is up to date (nothing to run), checked as ``run_job`` does.

    Reads the manifest and fingerprints the inputs; runs nothing and writes
    nothing.  False as soon as one stage is not done (a later stage's key
    may need that stage's outputs).
    """
    from walkswap.jobfile import Job, load_job

    if not isinstance(job, Job):
        job = load_job(job)
    if not os.path.isdir(job.output.dir):
        return False
    run = _Run(job, force=False, progress=False, log=None)
    run.silent = True
    run.frames = run.shot_frames = list(run.seq.frames)
    for stage in PIPELINE:
        if not _key_stage(run, stage):
            continue
        if not run.done(stage):
            return False
    return True


def _key_stage(run, stage) -> bool:
    """Record ``stage``'s key (the hash of its settings) in ``run``; False, and the
    stage marked absent, where the job leaves it out."""
    run.frames = run.shot_frames
    if not stage.when(run):
        run.absent.add(stage.name)
        if stage.name in _KEYED_WHEN_ABSENT:
            run.keys[stage.name] = _hash(stage.key(run))
        return False
    run.keys[stage.name] = _hash(stage.key(run))
    return True


def _check_upstream(run, stage, selected, frames) -> None:
    """Refuse to run ``stage`` alone before the stages it reads are done."""
    if stage.name == "plate":
        return
    ups = stage.upstream(run) + _READS.get(stage.name, ())
    for up in ups:
        if (up in selected and not (up == "plate" and frames is not None)) \
                or up not in run.keys or up in run.absent:
            continue        # run just before in this call (a plate partial is not the
            # plate), or not part of the job
        upstage = _STAGE[up]
        need = None
        if upstage.per_frame and stage.per_frame and frames is not None:
            need = [f for f in run.shot_frames if frames[0] <= f <= frames[1]]
        run.frames = run.shot_frames
        if not run.done(upstage, need):
            where = f" for frames {frames[0]}-{frames[1]}" if need is not None else ""
            raise InputError(f"stage {stage.name!r} needs stage {up!r} done{where} first "
                             f"(walkswap run {run.job.path} --stage {up})")


# -- the stage graph (frame chunks as tasks, for Dask and OpenCue) ---------------------

@dataclasses.dataclass(frozen=True)
class Task:
    """One task of a job's stage graph (:func:`stage_graph`).

    Attributes
    ----------
    id : str
        Unique in the graph: the stage's name for a whole-shot task
        (``"track"``, and ``"plate"`` for the plate's merge), ``NAME@A-B``
        for a frame chunk (``"matte@1001-1024"``, ``"plate@1001-1024"`` for a
        plate partial).
    stage : str
        The stage it runs.
    frames : (int, int) or None
        First and last frame, inclusive, of a chunk; None for a whole-shot task.
    deps : tuple of str
        The ids of the tasks that must finish first.

    Notes
    -----
    A task is run as ``run_job(job, stages=[task.stage], frames=task.frames)``,
    or on the command line as ``walkswap run JOB --stage STAGE [--frames A-B]``
    (:meth:`command`).
    """

    id: str
    stage: str
    frames: tuple | None
    deps: tuple

    def command(self, job_path) -> list:
        """The ``walkswap run`` arguments that run this task (after ``walkswap``)."""
        args = ["run", os.fspath(job_path), "--stage", self.stage]
        if self.frames is not None:
            args += ["--frames", f"{self.frames[0]}-{self.frames[1]}"]
        return args


def frame_chunks(frames, chunk) -> list:
    """``(first, last)`` of consecutive runs of ``chunk`` frames of ``frames`` (sorted).

    ``chunk`` None or at least the shot's length gives one range.  Frames are
    counted from the shot's first frame, so a shot with gaps still gets
    chunks of ``chunk`` frames.
    """
    frames = list(frames)
    if chunk is None or chunk >= len(frames):
        return [(frames[0], frames[-1])]
    if int(chunk) < 1:
        raise InputError(f"the chunk size must be a positive number of frames, got {chunk}")
    chunk = int(chunk)
    return [(frames[i], frames[min(i + chunk, len(frames)) - 1])
            for i in range(0, len(frames), chunk)]


#: Stages a stage reads the outputs of without their keys being in its own
#: (the preview movie is encoded from the composite's frames, but keyed on
#: what their pixels depend on): ordering only.
_READS = {"preview": ("composite",), "composite": ("track",)}


def _chunk_id(stage, rng) -> str:
    return f"{stage}@{rng[0]}-{rng[1]}"


def stage_graph(job, *, chunk=None) -> list:
    """The tasks that run a job, frame chunks as tasks, in an order that respects ``deps``.

    Per-frame stages (matte, refine, qc, render, composite) become one task
    per chunk of ``chunk`` frames; the plate becomes one partial per chunk
    (``plate@A-B``) and a merge (``plate``) that depends on all of them;
    whole-shot stages (track, occlusion, preview) are one task each.  A
    chunk depends on the same chunk of its per-frame upstream stages and on
    its whole-shot upstream tasks; a whole-shot task depends on every chunk
    of its per-frame upstream stages.  Stages the job does not have (qc
    without ``output.qc``, refine without ``matte.refine``, preview without
    ``output.preview`` or ffmpeg) are left out.

    Parameters
    ----------
    job : walkswap.jobfile.Job or str or os.PathLike
        A loaded job, or the job file.
    chunk : int, optional
        Frames per chunk; None: one chunk (the whole shot) per stage.

    Returns
    -------
    list of Task
    """
    from walkswap.jobfile import Job, load_job

    if not isinstance(job, Job):
        job = load_job(job)
    run = _Run(job, force=False, progress=False, log=None)
    run.frames = run.shot_frames = list(run.seq.frames)
    ranges = frame_chunks(run.shot_frames, chunk)
    tasks = []
    produced = {}          # stage -> the ids a downstream task waits for, per range or whole
    for stage in PIPELINE:
        if not stage.when(run):
            continue
        ups = [u for u in stage.upstream(run) + _READS.get(stage.name, ()) if u in produced]
        if stage.name == "plate":
            if len(ranges) > 1:
                parts = [Task(_chunk_id("plate", r), "plate", r, ()) for r in ranges]
                tasks += parts
                tasks.append(Task("plate", "plate", None, tuple(t.id for t in parts)))
            else:
                tasks.append(Task("plate", "plate", None, ()))
            produced["plate"] = {None: ("plate",)}
            continue
        if stage.per_frame:
            ids = {}
            for r in ranges:
                deps = []
                for u in ups:
                    deps += produced[u].get(r, produced[u].get(None, ()))
                task = Task(_chunk_id(stage.name, r) if len(ranges) > 1 else stage.name,
                            stage.name, r if len(ranges) > 1 else None, tuple(dict.fromkeys(deps)))
                tasks.append(task)
                ids[r] = (task.id,)
            ids[None] = tuple(i for r in ranges for i in ids[r])
            produced[stage.name] = ids
        else:
            deps = [i for u in ups for i in produced[u][None]]
            tasks.append(Task(stage.name, stage.name, None, tuple(dict.fromkeys(deps))))
            produced[stage.name] = {None: (stage.name,)}
    return tasks
