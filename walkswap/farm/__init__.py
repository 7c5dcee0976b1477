"""Running jobs on many machines: the stage graph as Dask tasks (:mod:`.dask_runner`).

See docs/farm.md.  The graph itself is :func:`walkswap.pipeline.stage_graph`.
"""
