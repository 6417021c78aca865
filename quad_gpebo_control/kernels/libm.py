"""The kernels call glibc's implementations of ``pow``, ``atan2`` and ``asin`` directly, not through wrappers.

numba binds the C math functions its code calls to the addresses its own
helper library was linked against (``numba/core/externals.py``): for ``pow``
that is a helper, ``numba_pow``, which calls glibc's compatibility symbol
``pow@GLIBC_2.2.5``, which calls the implementation (``__ieee754_pow``, the
FMA variant on this hardware) and then checks the result to set ``errno``.
CPython's ``**`` and ``math.atan2`` go through such a wrapper too. The
wrappers never change a value: they look at the implementation's result and
set ``errno`` (or, for the SVID compatibility symbols, call the error handler
that returns the same IEEE value in the POSIX mode every program runs in).
glibc still exports the bare implementations as ``__pow_finite``,
``__atan2_finite`` and ``__asin_finite`` (version ``GLIBC_2.15``, kept for
binaries built with ``-ffinite-math-only``), so the kernels call those: the
same function Python's ``**`` ends in, the same bits, without two or three
calls in between.

Measured (``perf``, 128 Monte Carlo runs x 50 s): the wrappers around ``pow``
were 3.6 % of a run-step (24 ``pow`` calls a step), those around ``atan2``
(6 a step) ~0.6 %.

:func:`bind_math` rebinds them in numba's symbol table. It must run after
numba's CPU target has installed its own math symbols (it forces that) and
before a kernel is compiled or loaded from the cache: object code is linked
against the symbol table when it is loaded, so cached kernels are bound too.
Where a symbol is missing (another C library, a glibc without the aliases)
numba's own binding stays, with the same results.
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["bind_math", "BOUND"]

# numba's name -> the bare implementation glibc exports (the wrappers' callee)
IMPLEMENTATIONS = {"pow": "__pow_finite", "atan2": "__atan2_finite", "asin": "__asin_finite"}
GLIBC_VERSION = b"GLIBC_2.15"

BOUND: dict[str, str] = {}  # what bind_math bound: numba's name -> the symbol now called


def _implementation_addresses() -> dict[str, int]:
    name = ctypes.util.find_library("m")
    if name is None:
        return {}
    try:
        libm = ctypes.CDLL(name)
        dlvsym = ctypes.CDLL(None).dlvsym
    except (OSError, AttributeError):  # no C math library to load, or no dlvsym (not glibc)
        return {}
    dlvsym.restype = ctypes.c_void_p
    dlvsym.argtypes = (ctypes.c_void_p, ctypes.c_char_p, ctypes.c_char_p)
    found = {}
    for numba_name, symbol in IMPLEMENTATIONS.items():
        address = dlvsym(libm._handle, symbol.encode(), GLIBC_VERSION)
        if address:
            found[numba_name] = address
    return found


def bind_math() -> dict[str, str]:
    """Bind ``pow``, ``atan2``, ``asin`` in numba's symbol table to glibc's bare implementations (once per
    process); returns :data:`BOUND`."""
    if BOUND:
        return BOUND
    addresses = _implementation_addresses()
    if not addresses:
        return BOUND
    import llvmlite.binding as ll
    from numba.core.registry import cpu_target

    cpu_target.target_context  # noqa: B018 (initialises the target: numba's own math symbols are installed now)
    for numba_name, address in addresses.items():
        ll.add_symbol(numba_name, address)
        BOUND[numba_name] = IMPLEMENTATIONS[numba_name]
    return BOUND
