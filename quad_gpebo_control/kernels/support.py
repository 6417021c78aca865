"""numba support of the kernels: the inline cost model, borrowed arrays, unchecked reads, the linear step.

Importing this module binds glibc's bare ``pow``, ``atan2``, ``asin`` (:mod:`.libm`) and registers the core's
equations with numba (:mod:`.equations`): every kernel module imports it before defining a kernel.
"""

from __future__ import annotations

import math

from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

from . import equations  # noqa: F401  (the core's equations, compiled: before any kernel compiles)
from .libm import bind_math

bind_math()  # glibc's pow, atan2, asin without their wrappers (the same values): before any kernel loads

__all__ = [
    'inlined_into_the_loop', 'borrowed', 'at', 'finite', 'LINEAR_STEP_TERMS', 'LS_CHAN', 'LS_REG', 'LS_ESO',
    'linear_step']


# ---------------------------------------------------------------- numerics

def inlined_into_the_loop(call, caller_ir, callee_ir) -> bool:
    """numba's inline cost model for the largest stage: inlined into :func:`run_steps` only (the Monte Carlo
    loop, ~8 % of a step), called everywhere else (each inlined copy costs compile time)."""
    return caller_ir.func_id.func_qualname == "run_steps"


@intrinsic
def borrowed(typingctx, arr):
    """The array ``arr`` (same data, shape, strides) without its reference count: for arrays the caller keeps
    alive for the whole call.

    numba counts references to an array's memory with atomic operations: every
    function that receives an array increments the count on entry and
    decrements it on exit, about 50 atomic operations per closed-loop step
    (15 % of a Monte Carlo run). A borrowed view has no count (``meminfo`` NULL),
    so the compiled code skips them; its slices are borrowed too. Only
    :func:`run_steps` uses it, on arrays its caller :func:`run_one` holds.
    """
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        src = context.make_array(arr)(context, builder, value=args[0])
        dst = context.make_array(arr)(context, builder)
        dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
        dst.parent = cgutils.get_null_value(dst.parent.type)
        dst.nitems, dst.itemsize, dst.data = src.nitems, src.itemsize, src.data
        dst.shape, dst.strides = src.shape, src.strides
        return dst._getvalue()

    return arr(arr), codegen


@intrinsic
def at(typingctx, v, index):
    """``v[index]`` of a 1-D C-contiguous array for an ``index`` known to lie in ``0 .. len(v) - 1``.

    numba reads ``v[i]`` for a signed ``i`` as ``v[i + len(v)]`` when ``i < 0``
    (Python's negative indices: two more instructions a read). The linear
    steps read ``v`` at column indices from :func:`.program.row_tables`, never
    negative, two hundred times a step, so they read with :func:`at` (-44 ns a
    Monte Carlo step, measured in one process). Like every read here it is not
    bounds-checked.
    """
    if not (isinstance(v, types.Array) and v.ndim == 1 and v.layout == "C" and isinstance(index, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, value=args[0])
        return builder.load(builder.gep(array.data, [args[1]]))

    return v.dtype(v, index), codegen


@njit(cache=True, error_model="numpy")
def finite(v):
    return math.isfinite(v)


LINEAR_STEP_TERMS = 8  # most nonzero terms in a row of a linear step (written out in linear_step)
LS_CHAN, LS_REG, LS_ESO = 0, 1, 2  # the step tables of m_cols: GPEBO channels, DREM regressors, ESO channels


@njit(cache=True, error_model="numpy", inline="always")
def linear_step(m, m_cols, f, c, v, vo, out, o):
    """``out[o:o+n] = M v[vo:vo+k]``, ``M = m[c]`` (n x k) stored by rows of nonzero terms
    (:func:`.program.row_tables`), as :class:`~quad_gpebo_control.observers.base.LinearStep` evaluates it.

    ``M`` is ``[Phi, Gamma0, Gamma1]`` side by side and ``v`` is ``[s, u(0), u(h)]``
    (an exact step of ``s' = A s + B u`` for ``u`` linear over the step).
    Exact zeros are skipped and each row summed left to right from its first
    term (an all-zero row gives ``0 * v[0]``), so the rounding is the
    reference's. ``m[c, i]``: row i's nonzero coefficients in column order;
    ``m_cols[f, c, i]`` (int): their count, then their columns (table ``f``:
    :data:`LS_CHAN`, :data:`LS_REG`, :data:`LS_ESO`). The sum runs over the
    nonzero terms only, no test per coefficient. Offsets instead of array views:
    a view costs two atomic reference-count operations, more than the row itself.

    A row holds at most :data:`LINEAR_STEP_TERMS` terms (``row_tables`` checks), so
    the terms after the first run over a loop of that constant length, which LLVM
    unrolls into straight-line code with an exit after the row's last term: a loop
    of the row's own length (1 to 7 terms) spent more on its set-up and exit than
    on the terms (-40 ns a Monte Carlo step, 6 channel and 3 regressor maps,
    measured in one process); ``v`` is read with :func:`at` (no negative-index
    handling, -44 ns more).
    """
    for i in range(m.shape[1]):
        n = m_cols[f, c, i, 0]
        if n == 0:
            out[o + i] = 0.0 * v[vo]
            continue
        acc = m[c, i, 0] * at(v, vo + m_cols[f, c, i, 1])
        for q in range(1, LINEAR_STEP_TERMS):  # a constant trip count: compiled as straight-line code
            if q >= n:
                break
            acc = acc + m[c, i, q] * at(v, vo + m_cols[f, c, i, 1 + q])
        out[o + i] = acc


