"""Running jobs on many machines (docs/farm.md).

- :mod:`walkswap.farm.dask_runner`: the stage graph as Dask tasks on a local
  cluster or a ``tcp://`` scheduler (``walkswap run --scheduler``);
- :mod:`walkswap.farm.opencue`: a job file as an OpenCue job built with
  OpenCue's own Python API (pyoutline; ``walkswap submit``): one layer per
  stage, the command lines of ``walkswap run JOB --stage NAME [--frames A-B]``.

The graph itself is :func:`walkswap.pipeline.stage_graph`.
"""
