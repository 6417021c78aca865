"""The compiled closed loop (numba): :mod:`.core` holds the kernels, :mod:`.program` their Python set-up.

``python -m quad_sim.cli.warm --warm`` compiles every kernel into
numba's on-disk cache (``make setup`` runs it), so later processes only load
the machine code; the cache is keyed by the sources' content and shared by
every copy of the package, a colcon install included
(:mod:`quad_gpebo_control.kernels.numba_cache`).
"""

from __future__ import annotations

from . import numba_cache  # noqa: F401  (before any kernel is defined: one cache for every copy of the package)
