"""One BLAS thread for our processes: the package's matrices are at most 12 x 12.

numpy's OpenBLAS starts a thread per core at import. Our per-step numerics
are numba kernels, and the few BLAS calls of the set-up are tiny, so those
threads never help; after a call they busy-wait for more work, on the core
our other process needs (a sweep's second worker, a node of the loop).
Measured on this 2-core machine: ``quad-gpebo bench`` timed the Monte Carlo
kernel at 1.50 CPU us per run-step with numpy's default threads and 0.99
with one (the same process otherwise), and a sweep worker spent 2.5 % of its
CPU samples in ``blas_thread_server``.

:func:`single_threaded_blas` asks every OpenBLAS loaded in this process for
one thread at run time (``openblas_set_num_threads(1)``, what
``OPENBLAS_NUM_THREADS=1`` does at load), so it works whatever imported numpy
first. A user's own ``OPENBLAS_NUM_THREADS`` wins: then nothing is changed.
The command line, every node's ``main()`` and every Monte Carlo job call it.
"""

from __future__ import annotations

import ctypes
import os
import sys

__all__ = ["single_threaded_blas"]

_SETTERS = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads", "openblas_set_num_threads64_",
            "openblas_set_num_threads")
_DONE: list[str] = []


def _loaded_openblas() -> list[str]:
    """Paths of the OpenBLAS libraries mapped into this process (Linux: ``/proc/self/maps``; elsewhere none)."""
    if not sys.platform.startswith("linux"):
        return []
    paths = []
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                fields = line.split(maxsplit=5)  # address, perms, offset, dev, inode[, path]
                path = fields[5].strip() if len(fields) == 6 else ""
                if "openblas" in os.path.basename(path).lower() and path not in paths:
                    paths.append(path)
    except OSError:
        return []
    return paths


def single_threaded_blas() -> list[str]:
    """Set every loaded OpenBLAS to one thread (once per library; not when ``OPENBLAS_NUM_THREADS`` is set).

    Imports numpy first (which loads its OpenBLAS). Returns the libraries set so far.
    """
    if "OPENBLAS_NUM_THREADS" in os.environ:
        return _DONE
    import numpy  # noqa: F401  (loads numpy's OpenBLAS)

    for path in _loaded_openblas():
        if path in _DONE:
            continue
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter.argtypes = (ctypes.c_int,)
                setter.restype = None
                setter(1)
                _DONE.append(path)
                break
    return _DONE
