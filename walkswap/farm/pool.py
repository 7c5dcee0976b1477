"""``walkswap run JOB --jobs N``: a job's stage graph on a pool of worker processes here.

The tasks of :func:`walkswap.pipeline.stage_graph` (frame chunks of the
per-frame stages, the whole-shot stages, and the plate as one task: its
partials are for a farm) run in ``N`` worker processes of this machine, and
read the shot through the run's decode cache (:mod:`walkswap.io.decode_cache`),
each task
as ``run_job(job, stages=[stage], frames=range)``, started as soon as the
tasks it depends on have finished: the chunks of the render-and-composite
stage run while others still refine mattes, and every core is busy.  The
workers are started with ``spawn`` (rendering holds an EGL context per
process; forking a process that has one is unsafe) and live for the whole
run, so a worker pays its imports and its renderer's start-up once.  The
outputs are byte for byte those of a one-process run (``--jobs 1``; see
docs/farm.md for why chunks give the same bytes).

The workers report their log lines and their frames done through a queue;
the parent prints the lines and, on a terminal, one line of frames done per
stage.  A worker dies with its parent (Linux), so a killed run leaves no
worker writing behind it.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time

from walkswap._cpu import available_cores
from walkswap.errors import InputError

__all__ = ["default_jobs", "chunk_frames", "run_pool"]

#: The matte's temporal chain restarts every this many frames (docs/farm.md):
#: matte chunks are multiples of it.
SEGMENT = 32
#: Chunks per worker aimed at (load balance against per-task start-up).
_CHUNKS_PER_WORKER = 4
#: The plate is one task on this machine, never partials: the one task keeps
#: about two cores busy (the counting, and the frames decoded two ahead on
#: threads), while partials cost their files (a histogram each, 177 MB at
#: 720p before compression) and their merge repeats the refining pass over
#: every frame in one task.  250 frames of 1280x720, 2 workers (BENCHMARKS.md):
#: 8 partials and their merge 25 s wall and 44 s CPU, the one task 8.7 s and
#: 15 s.  Partials are for a farm's machines (docs/farm.md).


def default_jobs() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    return available_cores()


def chunk_frames(n_frames: int, jobs: int) -> int:
    """Frames per chunk for ``jobs`` workers: a multiple of 32, about 4 chunks a worker."""
    per = n_frames / (max(1, int(jobs)) * _CHUNKS_PER_WORKER)
    return SEGMENT * max(1, math.ceil(per / SEGMENT))


# -- in the workers -------------------------------------------------------------------

_QUEUE = None


def _init_worker(queue) -> None:
    """A worker's start: the report queue, and death with the parent (Linux)."""
    global _QUEUE
    _QUEUE = queue
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, int(signal.SIGKILL))      # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
        if os.getppid() == 1:                        # the parent died before prctl
            os._exit(1)


_WARM = False


def _warm() -> None:
    """Import what the render and composite chunks need, in a worker with nothing to do yet."""
    global _WARM
    if not _WARM:
        _WARM = True
        import trimesh  # noqa: F401

        import walkswap.matte  # noqa: F401
        import walkswap.shadow  # noqa: F401
        from walkswap.avatar import gl

        gl.import_pyrender("the avatar")


def _run_task(job_path, task_id, stage, frames, force, progress, decode_cache):
    """One task in a worker: ``run_job`` for the stage (and frames); returns its status."""
    from walkswap.pipeline import run_job

    queue = _QUEUE

    def log(text):
        queue.put(("log", task_id, text))

    def report(label, done, total):
        queue.put(("progress", task_id, label, done, total))

    t0 = time.monotonic()
    result = run_job(job_path, stages=[stage], frames=frames, force=force,
                     progress=progress, log=log, report=report if progress else None,
                     decode_cache=decode_cache)
    return {"status": result["stages"].get(stage, "skipped"),
            "seconds": round(time.monotonic() - t0, 3)}


# -- in the parent ----------------------------------------------------------------------

class _Display:
    """The workers' lines, and on a terminal one line of frames done per stage."""

    def __init__(self, tasks, *, enabled, log, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.live = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.log = log
        self.tasks = {t.id: t for t in tasks}
        self.frames = {}         # task id -> frames it covers (None: a whole-shot task)
        self.fraction = {}       # task id -> fraction done
        self.lock = threading.Lock()
        self._drawn = False
        self._last = 0.0

    def set_frames(self, task_id, n) -> None:
        self.frames[task_id] = n

    def line(self, text) -> None:
        if not self.enabled:
            return
        with self.lock:
            self._clear()
            self.log(text)
            self._draw(force=True)

    def progress(self, task_id, done, total) -> None:
        if total:
            self.fraction[task_id] = min(1.0, done / total)
        if self.live:
            with self.lock:
                self._draw()

    def finished(self, task_id) -> None:
        self.fraction[task_id] = 1.0

    def _clear(self) -> None:
        if self._drawn:
            self.stream.write("\r\x1b[K")
            self.stream.flush()
            self._drawn = False

    def _draw(self, force=False) -> None:
        now = time.monotonic()
        if not self.live or (not force and now - self._last < 0.1):
            return
        self._last = now
        stages = {}
        for tid, task in self.tasks.items():
            n = self.frames.get(tid)
            if n is None or task.stage == "plate" and task.frames is None:
                continue
            done, total = stages.get(task.stage, (0.0, 0))
            stages[task.stage] = (done + n * self.fraction.get(tid, 0.0), total + n)
        parts = [f"{name} {int(done)}/{total}" for name, (done, total) in stages.items()
                 if 0 < done < total]
        if not parts:
            return
        self.stream.write("\r\x1b[K" + "  ".join(parts) + " frames")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        with self.lock:
            self._clear()
            self.live = False


def _drain(queue, display) -> None:
    while True:
        msg = queue.get()
        if msg is None:
            return
        if msg[0] == "log":
            display.line(msg[2])
        elif msg[0] == "progress":
            display.progress(msg[1], msg[3], msg[4])


def _graph(job, jobs, n_frames):
    """The job's tasks for ``jobs`` workers, the plate as one task."""
    import dataclasses

    from walkswap.pipeline import stage_graph

    tasks = stage_graph(job, chunk=chunk_frames(n_frames, jobs))
    partials = {t.id for t in tasks if t.stage == "plate" and t.frames is not None}
    return [dataclasses.replace(t, deps=tuple(d for d in t.deps if d not in partials))
            for t in tasks if t.id not in partials]


def run_pool(job, *, jobs=None, force=False, progress=True, log=None) -> dict:
    """Run a job's stage graph on ``jobs`` worker processes of this machine.

    Parameters
    ----------
    job : walkswap.jobfile.Job or str or os.PathLike
        A loaded job, or the job file.
    jobs : int, optional
        Worker processes; default the job's ``run.jobs``, else one per core
        (:func:`default_jobs`).  1 runs :func:`walkswap.pipeline.run_job` in
        this process.
    force, progress, log
        As for :func:`walkswap.pipeline.run_job`.

    Returns
    -------
    dict
        As :func:`walkswap.pipeline.run_job` returns it; ``stages`` holds
        ``"ran"`` where any chunk of the stage ran.

    Raises
    ------
    InputError, WalkswapError
        As ``run_job`` raises them; a task's error stops the run (the tasks
        not started are dropped, those running finish) and is raised here.
    """
    import concurrent.futures as cf
    import multiprocessing

    from walkswap.jobfile import Job, load_job
    from walkswap.pipeline import STAGES, output_files, run_job, up_to_date

    from walkswap import logs

    log = log or logs.info
    if not isinstance(job, Job):
        job = load_job(job)
    if jobs is None:
        jobs = job.run.jobs if job.run.jobs is not None else default_jobs()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"--jobs: expected a number of worker processes from 1, got {jobs!r}")
    if jobs == 1 or (not force and up_to_date(job)):
        return run_job(job, force=force, progress=progress, log=log)
    from walkswap.io import decode_cache as dc
    from walkswap.io import open_sequence

    inp = job.input
    seq = open_sequence(inp.spec, frames=list(inp.frames) if isinstance(
        inp.frames, tuple) else inp.frames, allow_gaps=inp.allow_gaps)
    shot = list(seq.frames)
    tasks = _graph(job, jobs, len(shot))
    if len(tasks) == len({t.stage for t in tasks}):       # one chunk: nothing to share out
        return run_job(job, force=force, progress=progress, log=log)
    # no more workers than a stage has chunks: the others would only start up
    jobs = min(jobs, max(sum(t.stage == s for t in tasks) for s in {t.stage for t in tasks}))
    job_path = os.path.abspath(job.path)
    # the frames decoded once, for every stage's workers (walkswap.io.decode_cache)
    cache = dc.folder_for(job.output.dir, seq, job.run.decode_cache)
    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue()
    display = _Display(tasks, enabled=progress, log=log)
    for t in tasks:
        if t.frames is not None:
            display.set_frames(t.id, sum(t.frames[0] <= f <= t.frames[1] for f in shot))
    drainer = threading.Thread(target=_drain, args=(queue, display), daemon=True)
    drainer.start()
    status = {}
    done, running = set(), {}
    todo = list(tasks)              # in dependency order: earlier stages first
    error = None
    warm = 0
    try:
        with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx,
                                    initializer=_init_worker, initargs=(queue,)) as pool:
            while todo or running:
                if error is None:
                    # whole-shot tasks first (the track, the occlusion mask): every
                    # chunk after them waits for them; the rest in stage order
                    ready = sorted((t for t in todo if set(t.deps) <= done),
                                   key=lambda t: t.frames is not None)
                    for task in ready:
                        if len(running) >= jobs:
                            break
                        todo.remove(task)
                        fut = pool.submit(_run_task, job_path, task.id, task.stage,
                                          task.frames, force, progress, cache)
                        running[fut] = task
                    # an idle worker (the plate is one task) imports what comes later
                    while todo and len(running) < jobs and warm < jobs:
                        warm += 1
                        running[pool.submit(_warm)] = None
                if not running:
                    break
                finished, _ = cf.wait(list(running), return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    task = running.pop(fut)
                    if task is None:            # a warm-up
                        continue
                    try:
                        value = fut.result()
                    except BaseException as exc:     # noqa: BLE001 - re-raised below
                        if error is None:
                            error = exc
                        continue
                    done.add(task.id)
                    display.finished(task.id)
                    if value["status"] == "ran" or task.stage not in status:
                        status[task.stage] = value["status"]
                if error is not None:
                    todo.clear()
    finally:
        queue.put(None)
        drainer.join(timeout=5)
        display.close()
    if error is not None:
        if isinstance(error, cf.process.BrokenProcessPool):
            raise InputError(f"a worker process of the run died ({error}); rerun to go on "
                             f"from the finished chunks", path=job.path) from None
        raise error
    dc.remove(job.output.dir)
    stages = {s: status[s] for s in STAGES if s in status}
    ran = [s for s, v in stages.items() if v == "ran"]
    if progress:
        log("everything up to date" if not ran else
            f"ran {', '.join(ran)} in {jobs} worker processes; results in {job.output.dir}")
    from walkswap.pipeline import MANIFEST_NAME

    return {"output": job.output.dir, "manifest": os.path.join(job.output.dir, MANIFEST_NAME),
            "stages": stages, "files": output_files(job, preview="preview" in stages)}
