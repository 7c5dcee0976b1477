"""Render-farm front ends: a job file as a farm job (``walkswap submit``).

:mod:`walkswap.farm.opencue` builds an OpenCue job with OpenCue's own Python
API (pyoutline): one layer per stage, the command lines of ``walkswap run
JOB --stage NAME [--frames A-B]``.  See docs/farm.md.
"""
