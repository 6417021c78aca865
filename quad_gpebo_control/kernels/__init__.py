"""The compiled closed loop (numba): :mod:`.core` holds the kernels, :mod:`.program` their Python set-up.

``python -m quad_gpebo_control.kernels --warm`` compiles every kernel into
numba's on-disk cache (``make setup`` runs it), so later processes only load
the machine code.
"""

from __future__ import annotations

import os

# numba caches next to the sources (__pycache__) and falls back to a user-wide
# directory when that is read-only (e.g. a colcon install); NUMBA_CACHE_DIR
# set by the user wins.
if "NUMBA_CACHE_DIR" not in os.environ:
    _here = os.path.dirname(os.path.abspath(__file__))
    if not os.access(_here, os.W_OK):
        os.environ["NUMBA_CACHE_DIR"] = os.path.join(os.path.expanduser("~"), ".cache", "quad_gpebo_control",
                                                     "numba")
