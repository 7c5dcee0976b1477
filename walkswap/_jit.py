"""Loading walkswap's compiled (numba) kernels.

Each compiled module has a numpy path beside it that gives the same bits
(the tests compare them).  A kernel module is imported on first use, never
at ``import walkswap``: numba takes a few tenths of a second to import.
"""

from __future__ import annotations

import importlib
import os

__all__ = ["NO_JIT_ENV", "load"]

#: Environment variable that, set to 1, keeps every stage on its numpy path.
NO_JIT_ENV = "WALKSWAP_NO_JIT"


def load(module: str):
    """The compiled kernel module ``module``, or None.

    None where numba is missing, the module fails to import or to load its
    cache, or ``WALKSWAP_NO_JIT=1``; the caller then runs its numpy path.
    Callers cache the answer (``functools.lru_cache``).
    """
    if os.environ.get(NO_JIT_ENV, "") not in ("", "0"):
        return None
    try:
        return importlib.import_module(module)
    except Exception:  # noqa: BLE001 - any failure to import or cache means: no JIT
        return None
