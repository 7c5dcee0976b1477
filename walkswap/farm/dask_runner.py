"""``walkswap run JOB... --scheduler local|tcp://HOST:PORT``: the stage graph as Dask tasks.

Each task of :func:`walkswap.pipeline.stage_graph` (a plate partial, a frame
chunk of a per-frame stage, a whole-shot stage) is submitted as one Dask
task that calls ``run_job(job, stages=[stage], frames=range)`` on a worker,
depending on the futures of the tasks it needs; several jobs go onto the
same cluster at once.  The workers are processes with one thread each
(rendering holds an EGL context per process), and they must see the job
files, the shots and the output folders at the same paths (shared storage,
see docs/farm.md).  ``dask.distributed`` is optional:
``pip install walkswap[dask]``.
"""

from __future__ import annotations

import logging
import os
import time
import uuid

from walkswap.errors import InputError

__all__ = ["run_on_dask", "MISSING_DASK"]

MISSING_DASK = ("running on a Dask cluster needs dask.distributed, which is not installed: "
                "pip install walkswap[dask]")


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise InputError(MISSING_DASK) from None
    return distributed


def _run_task(job_path, stage, frames, force, *_deps):
    """One task on a worker: the stage (for the frames) of the job; returns its status."""
    from walkswap.pipeline import run_job

    t0 = time.monotonic()
    result = run_job(job_path, stages=[stage], frames=frames, force=force, progress=False)
    return {"stage": stage, "frames": frames, "status": result["stages"].get(stage, "skipped"),
            "seconds": round(time.monotonic() - t0, 3)}


def _client(distributed, scheduler, workers):
    """A Client and the cluster this call made (None for an existing scheduler)."""
    if scheduler == "local":
        if workers < 1:
            raise InputError(f"--workers must be at least 1, got {workers}")
        cluster = distributed.LocalCluster(n_workers=int(workers), threads_per_worker=1,
                                           processes=True, dashboard_address=None,
                                           silence_logs=logging.ERROR)
        return distributed.Client(cluster), cluster
    if "://" not in scheduler:
        raise InputError(f"--scheduler: expected 'local' or an address like "
                         f"tcp://HOST:8786, got {scheduler!r}")
    try:
        return distributed.Client(scheduler, timeout="20s"), None
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


def run_on_dask(jobs, *, scheduler="local", workers=2, chunk=None, force=False,
                log=None) -> list:
    """Run jobs on a Dask cluster, their frame chunks as tasks.

    Parameters
    ----------
    jobs : sequence of str or os.PathLike
        Job files (their paths must be valid on the workers too).
    scheduler : str
        ``"local"``: a LocalCluster of ``workers`` processes on this
        machine, closed afterwards; else a scheduler's address
        (``tcp://HOST:8786``).
    workers : int
        Worker processes of a local cluster.
    chunk : int, optional
        Frames per chunk of the per-frame stages and the plate's partials;
        default: one chunk per stage (several jobs still run at once).
    force : bool
        Rerun every task.
    log : callable, optional
        One line per finished task and per job; default
        :func:`walkswap.logs.info`.

    Returns
    -------
    list of dict
        Per job: ``job`` (its path), ``output`` (its folder) and ``tasks``
        (task id -> ``"ran"`` or ``"skipped"``).

    Raises
    ------
    InputError
        dask.distributed missing, scheduler unreachable, bad job files, two
        jobs writing to the same folder.
    WalkswapError
        A task's error, as the task raised it (the other tasks are cancelled).
    """
    from walkswap import logs

    log = log or logs.info
    from walkswap.jobfile import load_job
    from walkswap.pipeline import stage_graph

    distributed = _import_distributed()
    loaded = [load_job(os.path.abspath(os.fspath(j))) for j in jobs]
    folders = {}
    for job in loaded:
        folder = os.path.realpath(job.output.dir)
        if folder in folders:
            other = folders[folder]
            what = f"job {job.path} is given twice" if other == job.path else \
                f"jobs {other} and {job.path} write to the same output folder {job.output.dir}"
            raise InputError(what)
        folders[folder] = job.path
    graphs = [stage_graph(job, chunk=chunk) for job in loaded]
    client, cluster = _client(distributed, scheduler, workers)
    token = uuid.uuid4().hex[:8]
    try:
        futures, owner = {}, {}
        for n, (job, graph) in enumerate(zip(loaded, graphs)):
            for task in graph:
                deps = [futures[(n, d)] for d in task.deps]
                fut = client.submit(_run_task, job.path, task.stage, task.frames, force, *deps,
                                    key=f"walkswap-{token}-{n}-{task.id}", pure=False,
                                    retries=0)
                futures[(n, task.id)] = fut
                owner[fut.key] = (n, task.id)
        results = [{"job": job.path, "output": job.output.dir, "tasks": {}} for job in loaded]
        left = [len(g) for g in graphs]
        try:
            for fut in distributed.as_completed(list(futures.values())):
                n, tid = owner[fut.key]
                value = fut.result()          # re-raises the task's own error
                results[n]["tasks"][tid] = value["status"]
                log(f"{loaded[n].path}: {tid}: {value['status']} "
                    f"({value['seconds']:.1f} s)")
                left[n] -= 1
                if left[n] == 0:
                    ran = sum(v == "ran" for v in results[n]["tasks"].values())
                    log(f"{loaded[n].path}: done, {ran} of {len(graphs[n])} task(s) ran; "
                        f"results in {loaded[n].output.dir}")
        except BaseException:
            client.cancel(list(futures.values()))
            raise
        for n, graph in enumerate(graphs):
            results[n]["tasks"] = {t.id: results[n]["tasks"][t.id] for t in graph}
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
