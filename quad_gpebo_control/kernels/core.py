"""The compiled closed loop: every per-step equation of the core, as numba kernels.

Each function is plain Python syntax compiled by numba (``@njit(cache=True)``,
no ``fastmath``: every operation is the IEEE operation Python performs, in the
same order, and ``math.sin`` etc. call the same scalar libm as Python's
``math`` module; ``error_model="numpy"``: a division by zero gives the IEEE
inf/NaN instead of raising, so a run that overflows carries non-finite values,
is detected and stopped, and cannot abort a batch). The equations, units and guards are those of the readable
modules they mirror, which keep the derivations:

* plant: :mod:`quad_gpebo_control.model` (model, mixer), :mod:`quad_sim.plant`
  (RK4, input held), :mod:`quad_gpebo_control.profiles` (piece tables);
* observers: :mod:`quad_gpebo_control.observers.gpebo` (ARGPEBO),
  :mod:`~quad_gpebo_control.observers.restarting`,
  :mod:`~quad_gpebo_control.observers.eso`,
  :mod:`~quad_gpebo_control.observers.finite_difference`;
* controller: :mod:`quad_gpebo_control.control.cnftsm` (CNFTSM),
  :mod:`~quad_gpebo_control.control.command_filter`, :mod:`~quad_gpebo_control.control.allocation`;
* :mod:`quad_gpebo_control.control.trajectories`, the Monte Carlo metric accumulators
  and divergence checks (:mod:`quad_gpebo_control.montecarlo.runner`).

Set-up (matrix exponentials, coefficient tables, parsing) stays in Python
(:mod:`.program`) and reaches the kernels as float64 arrays. State lives in
one float64 row per run (layout: the ``ST_*`` offsets below), so a run can be
stepped in pieces (progress, noise drawn in chunks) and a single run is a
batch of one: :func:`run_serial` and :func:`run_parallel` (``prange`` over
runs) both call :func:`run_one` for every run, so run i of a batch is the
single run bit for bit. The loop's arrays are :func:`borrowed` (no atomic
reference counts per step) and the large per-step stages
(:func:`observer_stage`, :func:`gpebo_update`, :func:`plant_step`) are inlined
into it (about 14 % of a Monte Carlo step; :func:`gpebo_update` into the loop
only, :func:`inlined_into_the_loop`, as each inlined copy costs compile time).

Numerical guards kept (documented where they are derived):

* allocation: ``sign(w^2) sqrt(|w^2|)`` (signed), ``w^2`` clipped to
  ``[0, w_max^2]`` before the square root (limited);
* CNFTSM: errors, estimates and the reference acceleration clipped to ``+-SIGNAL_LIMIT``; ``u_z + g``
  floored at ``thrust_floor``; the arcsin argument clipped to [-1, 1];
  non-finite estimates refused per channel (backward difference, no
  compensation);
* ARGPEBO: ``g/Delta -> gamma Delta h`` for ``|Delta| < 1e-150``, ``g = 1`` when
  ``gamma Delta^2 h`` overflows, no adaptation for a non-finite ``Delta``; a
  non-finite ``eta_hat`` update is skipped and a non-finite output replaced by
  the last finite one;
* odd/odd powers ``sign(v)|v|^r`` (0 at v = 0), even powers ``|v|^r``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.core import cgutils, types
from numba.extending import intrinsic

from ..control import smoothing
from .libm import bind_math

bind_math()  # glibc's pow, atan2, asin without their wrappers (the same values): before any kernel loads

SQRT2_2 = math.sqrt(2.0) / 2.0
_S4 = math.sqrt(2.0) / 4.0
SIGNAL_LIMIT = 1e6
TINY_DELTA = 1e-150

# ---- body rows (one per model): the coefficients and what follows from them
B_MASS, B_G, B_IX, B_IY, B_IZ, B_L, B_KT, B_KC, B_CT, B_CM = range(10)
B_DRAG = 10  # 6: A_i per channel
B_COUP = 16  # 3: (I_y - I_z)/I_x, (I_z - I_x)/I_y, (I_x - I_y)/I_z
B_SIZE = 19

# ---- per-run state row
ST_X = 0  # 12 plant state
ST_STARTED = 12  # observer stage has a previous pose
ST_YPREV = 13  # 6 previous pose (observer stage)
ST_OMEGA = 19  # 4 rotor speeds held since the previous pose
ST_FILT_ON = 23  # command filter started
ST_FILT = 24  # 4: phi_d, phi_d', theta_d, theta_d'
ST_HAS_LAST = 28  # controller has a previous pose (the fallback's backward difference)
ST_LAST_T = 29
ST_LAST_Y = 30  # 6
ST_PSI_PREV = 36  # last measured yaw of the observer (unwrap of the quaternion round trip)
ST_HAS_PSI = 37
ST_CPSI_PREV = 38  # last yaw the controller acted on (its own unwrap)
ST_HAS_CPSI = 39
ST_CPREV = 40  # 2: the commands phi_c, theta_c of the previous call (command filter)
ST_TRIG = 44  # 6: sin, cos of phi, theta, psi of the observer's last pose (reused by the next step's b0)
ST_OBS = 52  # observer state (below)
# restarting wrapper, at ST_OBS
R_K, R_SERVING, R_FRESH, R_READY, R_NEXT, R_RESTARTS, R_WEIGHT = range(7)
R_SLOTS = 8
# one GPEBO instance (slot), relative
G_S = 0  # 6 x 4: eps, omega, qf1, qf2
G_R = 24  # 6 x 2
G_PR = 36  # 6 x 2 last kappa_f^T q_f
G_ETA = 48  # 6 x 2
G_NU = 60  # 6
G_Y = 66  # 6
G_LAST = 72  # 12 last output (velocity 6, disturbance 6)
G_REG = 84  # up to 6 regressors x 15: z (8), delta (3), products (3), det
REG_SIZE = 15
G_SIZE = G_REG + 6 * REG_SIZE
# ESO at ST_OBS: z (6 x 3), y (6); finite difference at ST_OBS: y (6)
STATE_SIZE = ST_OBS + R_SLOTS + 2 * G_SIZE

# ---- plant work rows (plant_step's ws, (>= 6, 12))
P_X, P_K1, P_K2, P_K3, P_K4, P_TMP = range(6)

# ---- observer and controller work vector (1-D, W_SIZE): scratch at fixed offsets, no array views
W_V = 0  # 8: input vector of a linear step
W_Z = 8  # 8: copy of a regressor's z
W_OLD_ETA = 16  # 12: eta_hat before the update (overflow guard)
W_TR = 28  # 6: sin, cos of phi, theta, psi of the current pose
W_NEW = 34  # 12: the fresh instance's estimate (restarting wrapper)
W_RESET = 46  # 12: output of a restarted instance's reset (discarded)
W_REF = 58  # 12: reference, rows position, velocity, acceleration, (yaw, yaw rate, yaw acceleration)
W_X2 = 70  # 6: velocity estimate used by the law
W_ETA = 76  # 6: disturbance estimate used by the law
W_UPOS = 82  # 3: required position-channel inputs
W_ATT = 85  # 6: command filter values, rates, accelerations of phi_d, theta_d (row-major 3 x 2)
W_SIZE = 91

# ---- observer configuration vector
O_KIND = 0  # 0 gpebo, 1 eso, 2 none (finite difference)
O_PERIOD = 1
O_LAM = 2
O_H = 3  # GPEBO substep h = period / substeps
O_SUBSTEPS = 4
O_RHO = 5
O_RESTARTING = 6
O_RESTART_SAMPLES = 7
O_HANDOVER_SAMPLES = 8
O_RPHI, O_RC0, O_RC1 = 9, 10, 11  # scalar first-order-hold weights of r (lam, h)
O_NREG = 12
O_GAMMA = 13  # 6
O_REG_OF = 19  # 6: regressor index of each channel
O_SIZE = 25

# ---- controller configuration vector
C_ALPHA = 0  # 6: position x, y, z then attitude phi, theta, psi
C_BETA = 6
C_K1 = 12
C_K2 = 18
C_MN = 24  # m / (alpha n)
C_QP = 30  # beta q / p
C_EMN = 36  # m/n
C_EMN1 = 42  # (m - n)/n  (even power)
C_EPQ = 48  # p/q
C_E2PQ = 54  # (2q - p)/q
C_D = 60  # boundary layer
C_FLOOR = 61  # thrust floor
C_LIMITED = 62  # actuator mode: 0 signed, 1 limited
C_WMAX2 = 63  # rotor_speed_max ** 2
C_FILT = 64  # 11: command filter p00, p01, p10, p11, a0, a1, b0, b1, w_n^2, 2 zeta w_n, start (1: attitude)
C_SMOOTH = 75  # the shaping term's remedy: 0 paper, 1 regularised, 2 implicit (control/smoothing.py)
C_SWIDTH = 76  # 6: regularised widths per channel
C_PERIOD = 82  # control period h (implicit)
C_SIZE = 83

# ---- trajectory configuration vector
T_KIND = 0  # 0 helix, 1 hover, 2 step, 3 figure_eight
T_R, T_W, T_CLIMB, T_YAWA, T_YAWW = 1, 2, 3, 4, 5
T_CENTER = 6  # 3
T_STEP_TIME = 9
T_STEP = 10  # 3
T_SIZE = 13

# ---- loop options vector
L_RATE = 0  # control rate [Hz]; controller time t_k = k / rate
L_PERIOD = 1  # plant period 1/rate; plant time k * period
L_SUBSTEPS = 2  # RK4 steps per period
L_PLANT_LIMITED = 3
L_WMAX = 4
L_DELAYED, L_NOISY, L_QUANTISED = 5, 6, 7
L_MONITOR = 8  # accumulate metrics and check divergence
L_K_LATE = 9
L_ATT_LIMIT = 10
L_POS_LIMIT2 = 11
L_ROUNDTRIP = 12  # measured attitude through the quaternion round trip, as the nodes see it
L_SIZE = 13

REC_FIELDS = (("state", 12), ("disturbance", 6), ("velocity_hat", 6), ("disturbance_hat", 6), ("reference", 6),
              ("reference_rate", 6), ("u", 4), ("omega", 4), ("surface", 6))
REC_SIZE = 56

# ---- per-run metric row (Monte Carlo accumulators)
M_SQ, M_AB, M_SQ_LATE, M_PEAK = 0, 3, 6, 9
M_N_LATE = 12
M_ALIVE = 13
M_REASON = 14
M_T_DIVERGED = 15
M_REF = 16  # 3: p_d at the current step
M_SIZE = 19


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
def clip(v, low, high):
    """``low if v < low else high if v > high else v`` (NaN passes through)."""
    if v < low:
        return low
    if v > high:
        return high
    return v


@njit(cache=True, error_model="numpy")
def odd_power(v, r):
    """Real odd root power ``sign(v) |v|**r`` (``r = a/b``, a and b odd); 0 at v = 0."""
    if v != 0.0:
        return math.copysign(abs(v) ** r, v)
    return 0.0


regularised_power = njit(cache=True, error_model="numpy")(smoothing.regularised_power)
implicit_power = njit(cache=True, error_model="numpy")(smoothing.implicit_power)


@njit(cache=True, error_model="numpy")
def even_power(v, r):
    """Real power ``|v|**r`` (``r = a/b``, a even, b odd): never negative."""
    return abs(v) ** r


@njit(cache=True, error_model="numpy")
def sat(s, d):
    """``sat(S, d)``: ``sign(S)`` for ``|S| > d``, ``S/d`` inside."""
    return clip(s / d, -1.0, 1.0)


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


# ---------------------------------------------------------------- plant

@njit(cache=True, error_model="numpy")
def body_row(mass, gravity, ix, iy, iz, arm, k_t, k_c, c_t, c_m, out):
    """Model coefficients and ``A_i``, the gyroscopic coupling (:class:`quad_gpebo_control.model.RigidBody`)."""
    out[B_MASS], out[B_G], out[B_IX], out[B_IY], out[B_IZ] = mass, gravity, ix, iy, iz
    out[B_L], out[B_KT], out[B_KC], out[B_CT], out[B_CM] = arm, k_t, k_c, c_t, c_m
    kt_m = -k_t / mass
    out[B_DRAG + 0] = kt_m
    out[B_DRAG + 1] = kt_m
    out[B_DRAG + 2] = kt_m
    out[B_DRAG + 3] = -k_c * arm / ix
    out[B_DRAG + 4] = -k_c * arm / iy
    out[B_DRAG + 5] = -k_c / iz
    out[B_COUP + 0] = (iy - iz) / ix
    out[B_COUP + 1] = (iz - ix) / iy
    out[B_COUP + 2] = (ix - iy) / iz


@njit(cache=True, error_model="numpy")
def mixer(w1, w2, w3, w4, body):
    """Rotor speeds w (4) -> (U1, U2, U3, U4): ``U1 = C_T sum s_i``, ``U2 = sqrt2/2 l C_T (-s1 + s2 + s3 - s4)``,
    ``U3 = sqrt2/2 l C_T (s1 - s2 + s3 - s4)``, ``U4 = C_m (s1 + s2 - s3 - s4)``, ``s_i = w_i |w_i|``."""
    s1 = w1 * abs(w1)
    s2 = w2 * abs(w2)
    s3 = w3 * abs(w3)
    s4 = w4 * abs(w4)
    lct = SQRT2_2 * body[B_L] * body[B_CT]
    return (body[B_CT] * (s1 + s2 + s3 + s4), lct * (-s1 + s2 + s3 - s4), lct * (s1 - s2 + s3 - s4),
            body[B_CM] * (s1 + s2 - s3 - s4))


@njit(cache=True, error_model="numpy")
def piece_value(tab, f, j, i, t):
    """Piece ``i`` of profile ``j`` (0 force, 1 torque) of family ``f`` at ``t``: ``tab[f, j, i]`` =
    (start, kind, p0, p1, p2, p3).

    kind 0 ``constant V``; 1 ``step T0 BEFORE AFTER``; 2 ``ramp OFFSET SLOPE``
    (``offset + slope t``); 3 ``sine OFFSET AMPLITUDE OMEGA PHASE``
    (``offset + amplitude sin(omega t + phase)``).
    """
    kind = tab[f, j, i, 1]
    if kind == 0.0:
        return tab[f, j, i, 2]
    if kind == 1.0:
        return tab[f, j, i, 3] if t < tab[f, j, i, 2] else tab[f, j, i, 4]
    if kind == 2.0:
        return tab[f, j, i, 2] + tab[f, j, i, 3] * t
    return tab[f, j, i, 2] + tab[f, j, i, 3] * math.sin(tab[f, j, i, 4] * t + tab[f, j, i, 5])


@njit(cache=True, error_model="numpy")
def piecewise(tab, fam_n, f, j, t):
    """Profile ``j`` of family ``f``: ``pieces[i](t)`` on ``[starts[i], starts[i+1])``; 0 before the first start."""
    for i in range(fam_n[f, j] - 1, -1, -1):
        if t >= tab[f, j, i, 0]:
            return piece_value(tab, f, j, i, t)
    return 0.0


@njit(cache=True, error_model="numpy")
def scaled_values(fam_gain, family, fscale, tscale, f, tau):
    """``(F_d, tau_d)`` (6, accelerations) from the profile values ``f``, ``tau`` of the run's family: times
    the family's gains and the run's scales."""
    return (fscale * (fam_gain[family, 0] * f), fscale * (fam_gain[family, 1] * f),
            fscale * (fam_gain[family, 2] * f), tscale * (fam_gain[family, 3] * tau),
            tscale * (fam_gain[family, 4] * tau), tscale * (fam_gain[family, 5] * tau))


@njit(cache=True, error_model="numpy")
def profile_table(fam_tab, fam_n, period, substeps, k0, k1, prof):
    """Every family's profile values at the RK4 stage times of steps ``k0 .. k1-1`` (the same for every run of
    a batch, so a batch evaluates them once): ``prof[f, k - k0, s]`` = (F_d, tau_d profile) of family f at
    ``t_k = k period`` (s = 0), ``t_k + i h + h/2`` (s = 2i + 1) and ``t_k + i h + h`` (s = 2i + 2) for
    substep i, ``h = period / substeps`` (the times :func:`plant_step` uses, computed the same way)."""
    h = period / substeps
    for f in range(prof.shape[0]):
        for k in range(k0, k1):
            row = prof[f, k - k0]
            t = k * period
            _profiles_at(fam_tab, fam_n, f, t, row, 0)
            for i in range(substeps):
                t0 = t + i * h
                _profiles_at(fam_tab, fam_n, f, t0 + 0.5 * h, row, 2 * i + 1)
                _profiles_at(fam_tab, fam_n, f, t0 + h, row, 2 * i + 2)


@njit(cache=True, error_model="numpy")
def _profiles_at(fam_tab, fam_n, f, t, row, s):
    """``row[s] = (F_d profile, tau_d profile)`` of family ``f`` at ``t``."""
    row[s, 0], row[s, 1] = piecewise(fam_tab, fam_n, f, 0, t), piecewise(fam_tab, fam_n, f, 1, t)


@njit(cache=True, error_model="numpy")
def derivative(body, xs, xr, a, ext, out, orow):
    """``dx/dt`` at the state ``xs[xr]`` into ``out[orow]`` (rows of 2-D arrays), the paper's model
    (:meth:`quad_gpebo_control.model.RigidBody.derivative`); ``a`` = (U1/m, U2/I_x, U3/I_y, U4/I_z) (the inputs
    are held over the step: :func:`plant_step` divides once), ``ext`` the 6 disturbance accelerations."""
    phi, theta, psi = xs[xr, 3], xs[xr, 4], xs[xr, 5]
    vx, vy, vz, p, q, r = xs[xr, 6], xs[xr, 7], xs[xr, 8], xs[xr, 9], xs[xr, 10], xs[xr, 11]
    sphi, cphi, stheta, ctheta = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    spsi, cpsi = math.sin(psi), math.cos(psi)
    thrust = a[0]
    cs = cphi * stheta
    o = orow
    out[o, 0], out[o, 1], out[o, 2], out[o, 3], out[o, 4], out[o, 5] = vx, vy, vz, p, q, r
    out[o, 6] = body[B_DRAG + 0] * vx + thrust * (cs * cpsi + spsi * sphi) + ext[0]
    out[o, 7] = body[B_DRAG + 1] * vy + thrust * (cs * spsi - cpsi * sphi) + ext[1]
    out[o, 8] = body[B_DRAG + 2] * vz + thrust * cphi * ctheta - body[B_G] + ext[2]
    out[o, 9] = body[B_DRAG + 3] * p + a[1] + body[B_COUP + 0] * q * r + ext[3]
    out[o, 10] = body[B_DRAG + 4] * q + a[2] + body[B_COUP + 1] * p * r + ext[4]
    out[o, 11] = body[B_DRAG + 5] * r + a[3] + body[B_COUP + 2] * p * q + ext[5]


@njit(cache=True, error_model="numpy", inline="always")
def plant_step(body, x, omega, period, substeps, limited, wmax, prof, kk, fam_gain, family, fscale, tscale, ws):
    """Hold ``omega`` over ``[t_k, t_{k+1}]``: ``substeps`` classical RK4 steps of x in place.

    The disturbance is evaluated at the RK4 stage times: ``prof[family, kk]``
    holds the profile values there (:func:`profile_table` of step k), scaled
    per run (:func:`scaled_values`). In limited mode the rotor speeds are
    clipped to ``[0, w_max]`` first. ``ws`` is a (>= 6, 12) work array: rows
    ``P_X`` (the state being integrated), ``P_K1 .. P_K4`` (slopes), ``P_TMP``
    (stage state).
    """
    if limited:
        u = mixer(clip(omega[0], 0.0, wmax), clip(omega[1], 0.0, wmax), clip(omega[2], 0.0, wmax),
                  clip(omega[3], 0.0, wmax), body)
    else:
        u = mixer(omega[0], omega[1], omega[2], omega[3], body)
    a = (u[0] / body[B_MASS], u[1] / body[B_IX], u[2] / body[B_IY], u[3] / body[B_IZ])
    h = period / substeps
    row = prof[family, kk]
    for j in range(12):
        ws[P_X, j] = x[j]
    d1 = scaled_values(fam_gain, family, fscale, tscale, row[0, 0], row[0, 1])
    for i in range(substeps):
        d0 = d1
        dm = scaled_values(fam_gain, family, fscale, tscale, row[2 * i + 1, 0], row[2 * i + 1, 1])
        d1 = scaled_values(fam_gain, family, fscale, tscale, row[2 * i + 2, 0], row[2 * i + 2, 1])
        derivative(body, ws, P_X, a, d0, ws, P_K1)
        for j in range(12):
            ws[P_TMP, j] = ws[P_X, j] + 0.5 * h * ws[P_K1, j]
        derivative(body, ws, P_TMP, a, dm, ws, P_K2)
        for j in range(12):
            ws[P_TMP, j] = ws[P_X, j] + 0.5 * h * ws[P_K2, j]
        derivative(body, ws, P_TMP, a, dm, ws, P_K3)
        for j in range(12):
            ws[P_TMP, j] = ws[P_X, j] + h * ws[P_K3, j]
        derivative(body, ws, P_TMP, a, d1, ws, P_K4)
        for j in range(12):
            ws[P_X, j] = ws[P_X, j] + (h / 6.0) * (ws[P_K1, j] + 2.0 * (ws[P_K2, j] + ws[P_K3, j]) + ws[P_K4, j])
    for j in range(12):
        x[j] = ws[P_X, j]


@njit(cache=True, error_model="numpy")
def lumped_disturbance(body, x, ext, out):
    """The paper's eta_2: ``[F_d, tau_d + gyroscopic coupling]`` (6)."""
    p, q, r = x[9], x[10], x[11]
    out[0], out[1], out[2] = ext[0], ext[1], ext[2]
    out[3] = ext[3] + body[B_COUP + 0] * q * r
    out[4] = ext[4] + body[B_COUP + 1] * p * r
    out[5] = ext[5] + body[B_COUP + 2] * p * q


@njit(cache=True, error_model="numpy", inline="always")
def attitude_trig(phi, theta, psi, tr, o):
    """``tr[o:o+6] = (sin phi, cos phi, sin theta, cos theta, sin psi, cos psi)``."""
    tr[o], tr[o + 1], tr[o + 2], tr[o + 3] = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    tr[o + 4], tr[o + 5] = math.sin(psi), math.cos(psi)


@njit(cache=True, error_model="numpy", inline="always")
def channel_inputs(body, u, tr, o):
    """Known input ``b_i`` of each channel (6-tuple): ``U1/m`` times the body z axis (minus g on z), ``U2/I_x`` ...

    ``u`` = (U1..U4); ``tr[o:o+6]``: :func:`attitude_trig` of the attitude.
    """
    sphi, cphi, stheta, ctheta, spsi, cpsi = tr[o], tr[o + 1], tr[o + 2], tr[o + 3], tr[o + 4], tr[o + 5]
    cs = cphi * stheta
    tx, ty, tz = cs * cpsi + spsi * sphi, cs * spsi - cpsi * sphi, cphi * ctheta
    a = u[0] / body[B_MASS]
    return (a * tx, a * ty, a * tz - body[B_G], u[1] / body[B_IX], u[2] / body[B_IY], u[3] / body[B_IZ])


# ---------------------------------------------------------------- measurement as the nodes see it

@njit(cache=True, error_model="numpy")
def quaternion_round_trip(phi, theta, psi, out):
    """Euler -> quaternion -> Euler (:mod:`quad_gpebo_control.ros.codec`): the attitude a node reads."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    x = sr * cp * cy - cr * sp * sy
    y = cr * sp * cy + sr * cp * sy
    z = cr * cp * sy - sr * sp * cy
    w = cr * cp * cy + sr * sp * sy
    n2 = x * x + y * y + z * z + w * w
    if abs(n2 - 1.0) > 1e-12:
        n = math.sqrt(n2)
        x, y, z, w = x / n, y / n, z / n, w / n
    r32 = 2.0 * (w * x + y * z)
    r33 = 1.0 - 2.0 * (x * x + y * y)
    r31 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (w * z + x * y)
    r11 = 1.0 - 2.0 * (y * y + z * z)
    out[0] = math.atan2(r32, r33)
    out[1] = math.atan2(-r31, math.sqrt(r32 * r32 + r33 * r33))
    out[2] = math.atan2(r21, r11)


@njit(cache=True, error_model="numpy", inline="always")
def body_twist(tr, o, velocity, out):
    """``(R^T v, p, q, r)`` from the core's velocity (the observer node's odometry twist); ``tr[o:o+6]``: the
    pose's :func:`attitude_trig`."""
    sf, cf, st, ct, sp, cp = tr[o], tr[o + 1], tr[o + 2], tr[o + 3], tr[o + 4], tr[o + 5]
    vx, vy, vz = velocity[0], velocity[1], velocity[2]
    dphi, dtheta, dpsi = velocity[3], velocity[4], velocity[5]
    a, b = cp * st, sp * st
    out[0] = cp * ct * vx + sp * ct * vy - st * vz
    out[1] = (a * sf - sp * cf) * vx + (b * sf + cp * cf) * vy + ct * sf * vz
    out[2] = (a * cf + sp * sf) * vx + (b * cf - cp * sf) * vy + ct * cf * vz
    out[3] = dphi - st * dpsi
    out[4] = cf * dtheta + sf * ct * dpsi
    out[5] = -sf * dtheta + cf * ct * dpsi


@njit(cache=True, error_model="numpy")
def core_velocity(pose, twist, out):
    """World velocity + Euler rates from a body twist at ``pose`` (the controller node's reading)."""
    u, v, w, p, q, r = twist[0], twist[1], twist[2], twist[3], twist[4], twist[5]
    phi, theta, psi = pose[3], pose[4], pose[5]
    sf, cf, st, ct, sp, cp = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta), math.sin(psi), \
        math.cos(psi)
    a, b = cp * st, sp * st
    out[0] = cp * ct * u + (a * sf - sp * cf) * v + (a * cf + sp * sf) * w
    out[1] = sp * ct * u + (b * sf + cp * cf) * v + (b * cf - cp * sf) * w
    out[2] = -st * u + ct * sf * v + ct * cf * w
    c = sf * q + cf * r
    out[3] = p + st * c / ct
    out[4] = cf * q - sf * r
    out[5] = c / ct


@njit(cache=True, error_model="numpy")
def unwrap(angle, previous):
    """``angle + 2 pi n`` closest to ``previous``."""
    two_pi = 2.0 * math.pi
    return angle + two_pi * round((previous - angle) / two_pi)


@njit(cache=True, error_model="numpy")
def standard_normal_into(generator, out):
    """Fill ``out`` (2-D) with standard normal draws of ``generator`` (a ``numpy.random.Generator``), row by row:
    the numbers ``generator.standard_normal(out=out)`` gives, in the same order.

    numba compiles NumPy's own ziggurat (its port of NumPy's ``distributions.c``,
    the same tables and tail) against the same bit generator, so the stream is
    NumPy's draw for draw (``test_montecarlo`` compares millions of draws); it
    skips NumPy's per-draw indirect call: 6.7 against 11.5 ns a draw here, six a
    Monte Carlo run-step.
    """
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = generator.standard_normal()


@njit(cache=True, error_model="numpy")
def measure(lo, pose, k, latency, std, noise, j, quanta, hist, y):
    """The pose the observer and controller see at step ``k`` (Monte Carlo corruption), into ``y`` (6).

    ``y = q floor((p(t_{k-L}) + sigma n_k) / q + 1/2)`` per channel: the true
    pose ``latency`` steps old (``hist`` (L, 6) is the run's ring buffer; the
    first pose is held for ``k < latency``), plus ``std`` times the standard
    normal draw ``noise[j]``, rounded to the quantum (none where ``q = 0``).
    Each stage is on when its flag in ``lo`` is.
    """
    for i in range(6):
        y[i] = pose[i]
    if lo[L_DELAYED] != 0.0:
        n = hist.shape[0]
        for i in range(6):
            hist[k % n, i] = y[i]
        lag = latency if latency < k else k
        for i in range(6):
            y[i] = hist[(k - lag) % n, i]
    if lo[L_NOISY] != 0.0:
        for i in range(6):
            y[i] = y[i] + std[i] * noise[j, i]
    if lo[L_QUANTISED] != 0.0:
        for i in range(6):
            q = quanta[i]
            if q > 0.0:
                y[i] = math.floor(y[i] / q + 0.5) * q


# ---------------------------------------------------------------- trajectories

@njit(cache=True, error_model="numpy")
def _sine(amplitude, rate, t, phase, out, o):
    """``A sin(w t + phase)`` and its first two derivatives into out[o], out[o + 3], out[o + 6]."""
    arg = rate * t + phase
    s, c = math.sin(arg), math.cos(arg)
    out[o] = amplitude * s
    out[o + 3] = amplitude * rate * c
    out[o + 6] = -amplitude * rate * rate * s


@njit(cache=True, error_model="numpy")
def trajectory(tc, t, ref, o):
    """Reference at ``t`` into ``ref[o:o+12]``, row-major (4, 3): rows position, velocity, acceleration and
    (yaw, yaw rate, yaw acceleration) (:mod:`quad_gpebo_control.control.trajectories`)."""
    kind = tc[T_KIND]
    cx, cy, cz = tc[T_CENTER], tc[T_CENTER + 1], tc[T_CENTER + 2]
    if kind == 1.0 or kind == 2.0:  # hover, step: the centre (+ step from step_time on), yaw 0
        on = 1.0 if (kind == 2.0 and t >= tc[T_STEP_TIME]) else 0.0
        for i in range(3):
            off = on * tc[T_STEP + i] if kind == 2.0 else 0.0
            ref[o + i] = tc[T_CENTER + i] + off
            ref[o + 3 + i] = 0.0
            ref[o + 6 + i] = 0.0
            ref[o + 9 + i] = 0.0
        return
    if kind == 0.0:  # helix
        _sine(tc[T_R], tc[T_W], t, np.pi / 2, ref, o)
        _sine(tc[T_R], tc[T_W], t, 0.0, ref, o + 1)
        ref[o + 2], ref[o + 5], ref[o + 8] = tc[T_CLIMB] * t, tc[T_CLIMB], 0.0
    else:  # figure eight
        _sine(tc[T_R], tc[T_W], t, 0.0, ref, o)
        _sine(tc[T_R] / 2, 2 * tc[T_W], t, 0.0, ref, o + 1)
        ref[o + 2], ref[o + 5], ref[o + 8] = 0.0, 0.0, 0.0
    ref[o] = cx + ref[o]
    ref[o + 1] = cy + ref[o + 1]
    ref[o + 2] = cz + ref[o + 2]
    arg = tc[T_YAWW] * t + 0.0
    s, c = math.sin(arg), math.cos(arg)
    a, w = tc[T_YAWA], tc[T_YAWW]
    ref[o + 9], ref[o + 10], ref[o + 11] = a * s, a * w * c, -a * w * w * s


# ---------------------------------------------------------------- observers

@njit(cache=True, error_model="numpy", inline="always")
def gpebo_output(oc, st, base, est, eo):
    """``xi = eta_hat / (1 - w_c)``; ``x2_hat = chi xi_1 + Ichi xi_2 + eps``, ``eta_2_hat = xi_2`` into
    ``est[eo:eo+12]``."""
    rho = oc[O_RHO]
    for i in range(6):
        reg = base + G_REG + REG_SIZE * int(oc[O_REG_OF + i])
        nu = st[base + G_NU + i]
        w = 1.0 - rho if nu > 1.0 - rho else nu
        gain = 1.0 / (1.0 - w)
        xi1 = gain * st[base + G_ETA + 2 * i]
        xi2 = gain * st[base + G_ETA + 2 * i + 1]
        est[eo + i] = st[reg] * xi1 + st[reg + 1] * xi2 + st[base + G_S + 4 * i]
        est[eo + 6 + i] = xi2


@njit(cache=True, error_model="numpy")
def gpebo_reset(oc, st, base, y, est, eo):
    """The paper's initial conditions at the first sample ``y`` (6); the output into ``est[eo:eo+12]``."""
    for j in range(int(oc[O_NREG])):
        reg = base + G_REG + REG_SIZE * j
        st[reg] = 1.0
        for m in range(1, REG_SIZE):
            st[reg + m] = 0.0
    lam = oc[O_LAM]
    zero = 0.0 * y[0]
    for i in range(6):
        s = base + G_S + 4 * i
        st[s], st[s + 1], st[s + 2], st[s + 3] = zero, lam * y[i], zero, zero
        for m in range(2):
            st[base + G_R + 2 * i + m] = zero
            st[base + G_PR + 2 * i + m] = zero
            st[base + G_ETA + 2 * i + m] = zero
        st[base + G_NU + i] = 1.0
        st[base + G_Y + i] = y[i]
    gpebo_output(oc, st, base, est, eo)
    for m in range(12):
        st[base + G_LAST + m] = est[eo + m]


@njit(cache=True, error_model="numpy")
def adaptation_step(gamma, det, h):
    """``(g, g/Delta)`` of the exact update-law step, ``g = -expm1(-gamma Delta^2 h)``.

    Guards: ``g/Delta -> gamma Delta h`` for ``|Delta| < 1e-150``; an overflowing
    ``gamma Delta^2 h`` gives ``g = 1``; a non-finite ``Delta`` gives ``(0, 0)``.
    """
    if not math.isfinite(det):
        return 0.0, 0.0
    a = gamma * det * det * h
    g = -math.expm1(-a)
    return g, (gamma * det * h if abs(det) < TINY_DELTA else g / det)


@njit(cache=True, error_model="numpy", inline="always")
def regressor_step(m_reg, m_cols, j, reg_w, st, reg, ws):
    """One (sub)step of DREM regressor ``j`` at ``st[reg:]``: ``z <- e^{M h} z``, ``delta`` filtered,
    ``Delta = det(delta)``."""
    for m in range(8):
        ws[W_Z + m] = st[reg + m]
    linear_step(m_reg, m_cols, LS_REG, j, ws, W_Z, st, reg)
    kf11, kf12, kf21, kf22 = st[reg + 4], st[reg + 5], st[reg + 6], st[reg + 7]
    p0 = kf11 * kf11 + kf21 * kf21
    p1 = kf11 * kf12 + kf21 * kf22
    p2 = kf12 * kf12 + kf22 * kf22
    phi, c0, c1 = reg_w[j, 0], reg_w[j, 1], reg_w[j, 2]
    st[reg + 8] = phi * st[reg + 8] + c0 * st[reg + 11] + c1 * p0
    st[reg + 9] = phi * st[reg + 9] + c0 * st[reg + 12] + c1 * p1
    st[reg + 10] = phi * st[reg + 10] + c0 * st[reg + 13] + c1 * p2
    st[reg + 11], st[reg + 12], st[reg + 13] = p0, p1, p2
    st[reg + 14] = st[reg + 8] * st[reg + 10] - st[reg + 9] * st[reg + 9]


@njit(cache=True, error_model="numpy", inline=inlined_into_the_loop)
def gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, base, y, b0, b1, est, eo, ws):
    """One sample of the six-channel ARGPEBO (:class:`~quad_gpebo_control.observers.gpebo.Gpebo`).

    ``b0``, ``b1``: the channel inputs (6-tuples) at the previous and current
    sample; the estimate into ``est[eo:eo+12]``; ``ws``: the work vector.
    """
    n = int(oc[O_SUBSTEPS])
    h = oc[O_H]
    for m in range(12):
        ws[W_OLD_ETA + m] = st[base + G_ETA + m]
    phi_r, c0, c1 = oc[O_RPHI], oc[O_RC0], oc[O_RC1]
    for sub in range(n):
        w0, w1 = sub / n, (sub + 1) / n
        for j in range(int(oc[O_NREG])):
            regressor_step(m_reg, m_cols, j, reg_w, st, base + G_REG + REG_SIZE * j, ws)
        for i in range(6):
            y0, y1, bb0, bb1 = st[base + G_Y + i], y[i], b0[i], b1[i]
            s = base + G_S + 4 * i
            for m in range(4):
                ws[W_V + m] = st[s + m]
            ws[W_V + 4] = bb0 + (bb1 - bb0) * w0
            ws[W_V + 5] = y0 + (y1 - y0) * w0
            ws[W_V + 6] = bb0 + (bb1 - bb0) * w1
            ws[W_V + 7] = y0 + (y1 - y0) * w1
            linear_step(m_chan, m_cols, LS_CHAN, i, ws, W_V, st, s)
            reg = base + G_REG + REG_SIZE * int(oc[O_REG_OF + i])
            kf11, kf12, kf21, kf22 = st[reg + 4], st[reg + 5], st[reg + 6], st[reg + 7]
            p0 = kf11 * st[s + 2] + kf21 * st[s + 3]  # kappa_f^T q_f
            p1 = kf12 * st[s + 2] + kf22 * st[s + 3]
            r, pr = base + G_R + 2 * i, base + G_PR + 2 * i
            st[r] = phi_r * st[r] + c0 * st[pr] + c1 * p0
            st[r + 1] = phi_r * st[r + 1] + c0 * st[pr + 1] + c1 * p1
            st[pr], st[pr + 1] = p0, p1
            # Y = adj(delta) r, then the exact update-law step
            d11, d12, d22 = st[reg + 8], st[reg + 9], st[reg + 10]
            y_1 = d22 * st[r] - d12 * st[r + 1]
            y_2 = -d12 * st[r] + d11 * st[r + 1]
            g, gain = adaptation_step(oc[O_GAMMA + i], st[reg + 14], h)
            if g != 0.0 or gain != 0.0:  # else nothing adapts (Delta = 0 or not finite)
                st[base + G_NU + i] *= 1.0 - g
                keep = 1.0 - g
                e = base + G_ETA + 2 * i
                st[e], st[e + 1] = keep * st[e] + gain * y_1, keep * st[e + 1] + gain * y_2
    for i in range(6):
        st[base + G_Y + i] = y[i]
    gpebo_output(oc, st, base, est, eo)
    ok = True
    for m in range(12):
        if not math.isfinite(est[eo + m]):
            ok = False
    if not ok:
        # overflow guard: skip the non-finite updates of eta_hat, hold the outputs at the last finite ones
        for m in range(12):
            if not math.isfinite(st[base + G_ETA + m]):
                st[base + G_ETA + m] = ws[W_OLD_ETA + m]
        gpebo_output(oc, st, base, est, eo)
        for m in range(12):
            if not math.isfinite(est[eo + m]):
                est[eo + m] = st[base + G_LAST + m]
    for m in range(12):
        st[base + G_LAST + m] = est[eo + m]


@njit(cache=True, error_model="numpy")
def smootherstep(s):
    """``s^3 (10 - 15 s + 6 s^2)`` on [0, 1], 0 below and 1 above."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@njit(cache=True, error_model="numpy")
def _slot(oc, index):
    return ST_OBS + R_SLOTS + G_SIZE * index


@njit(cache=True, error_model="numpy")
def restarting_reset(oc, st, y, est):
    """Slot 0 starts from ``y``; slot 1 waits for the first restart (:mod:`~.observers.restarting`)."""
    r = ST_OBS
    st[r + R_K], st[r + R_SERVING], st[r + R_FRESH], st[r + R_READY] = 0.0, 0.0, -1.0, -1.0
    st[r + R_NEXT], st[r + R_RESTARTS], st[r + R_WEIGHT] = oc[O_RESTART_SAMPLES], 0.0, 0.0
    gpebo_reset(oc, st, _slot(oc, 0), y, est, 0)


@njit(cache=True, error_model="numpy")
def restarting_update(oc, m_chan, m_reg, m_cols, reg_w, st, y, b0, b1, est, ws):
    """Two staggered GPEBOs, periodic restarts, smootherstep hand-over."""
    r = ST_OBS
    st[r + R_K] += 1.0
    k = st[r + R_K]
    serving = int(st[r + R_SERVING])
    gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, _slot(oc, serving), y, b0, b1, est, 0, ws)
    fresh = int(st[r + R_FRESH])
    if fresh < 0:
        if k >= st[r + R_NEXT]:
            fresh = 1 - serving
            st[r + R_FRESH] = fresh
            gpebo_reset(oc, st, _slot(oc, fresh), y, ws, W_RESET)
            st[r + R_READY] = -1.0
            st[r + R_RESTARTS] += 1.0
            while st[r + R_NEXT] <= k:  # skipped if a hand-over overran a grid time
                st[r + R_NEXT] += oc[O_RESTART_SAMPLES]
        return
    gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, _slot(oc, fresh), y, b0, b1, ws, W_NEW, ws)
    if st[r + R_READY] < 0.0:
        nu_max = st[_slot(oc, fresh) + G_NU]
        for i in range(1, 6):
            nu_max = max(nu_max, st[_slot(oc, fresh) + G_NU + i])
        if nu_max >= 1.0 - oc[O_RHO]:
            return  # before its finite time: not an estimate yet
        st[r + R_READY] = k
    handover = oc[O_HANDOVER_SAMPLES]
    s = 1.0 if handover == 0.0 else (k - st[r + R_READY]) / handover
    weight = smootherstep(s)
    st[r + R_WEIGHT] = weight
    if s >= 1.0:
        st[r + R_SERVING], st[r + R_FRESH], st[r + R_READY], st[r + R_WEIGHT] = fresh, -1.0, -1.0, 0.0
        for m in range(12):
            est[m] = ws[W_NEW + m]
        return
    for m in range(12):
        est[m] = est[m] + weight * (ws[W_NEW + m] - est[m])


@njit(cache=True, error_model="numpy")
def eso_reset(st, y, est):
    """``x1_hat = y``, ``x2_hat = x3_hat = 0``."""
    zero = 0.0 * y[0]
    for i in range(6):
        z = ST_OBS + 3 * i
        st[z], st[z + 1], st[z + 2] = y[i], zero, zero
        st[ST_OBS + 18 + i] = y[i]
        est[i], est[6 + i] = zero, zero


@njit(cache=True, error_model="numpy")
def eso_update(m_eso, m_cols, st, y, b0, b1, est, ws):
    """Linear ESO per channel, stepped exactly for inputs ``[b, x1]`` linear over the step."""
    for i in range(6):
        z = ST_OBS + 3 * i
        ws[W_V], ws[W_V + 1], ws[W_V + 2] = st[z], st[z + 1], st[z + 2]
        ws[W_V + 3], ws[W_V + 4], ws[W_V + 5], ws[W_V + 6] = b0[i], st[ST_OBS + 18 + i], b1[i], y[i]
        linear_step(m_eso, m_cols, LS_ESO, i, ws, W_V, st, z)
        st[ST_OBS + 18 + i] = y[i]
        est[i], est[6 + i] = st[z + 1], st[z + 2]


@njit(cache=True, error_model="numpy")
def fd_reset(st, y, est):
    for i in range(6):
        st[ST_OBS + i] = y[i]
        est[i] = 0.0 * y[i]
        est[6 + i] = 0.0 * y[i]


@njit(cache=True, error_model="numpy")
def fd_update(oc, st, y, est):
    """``x2_hat = (y_k - y_{k-1}) / h``, ``eta_2_hat = 0``."""
    for i in range(6):
        est[i] = (y[i] - st[ST_OBS + i]) / oc[O_PERIOD]
        est[6 + i] = 0.0 * y[i]
        st[ST_OBS + i] = y[i]


@njit(cache=True, error_model="numpy", inline="always")
def observer_stage(oc, m_chan, m_reg, reg_w, m_eso, m_cols, obs_body, st, y, est, ws):
    """The observer node's step: reset at the first pose, else update with the held rotor speeds.

    ``est`` (12) receives ``x2_hat`` (6) and ``eta_2_hat`` (6). The channel inputs
    ``b0``, ``b1`` use the observer's nominal model at the previous and current
    attitude with the rotor speeds ``st[ST_OMEGA:]`` held in between.
    ``ws``: the work vector (:data:`W_SIZE`).
    """
    kind = oc[O_KIND]
    attitude_trig(y[3], y[4], y[5], ws, W_TR)
    if st[ST_STARTED] == 0.0:
        if kind == 0.0:
            if oc[O_RESTARTING] != 0.0:
                restarting_reset(oc, st, y, est)
            else:
                gpebo_reset(oc, st, ST_OBS + R_SLOTS, y, est, 0)
        elif kind == 1.0:
            eso_reset(st, y, est)
        else:
            fd_reset(st, y, est)
        st[ST_STARTED] = 1.0
    else:
        u = mixer(st[ST_OMEGA], st[ST_OMEGA + 1], st[ST_OMEGA + 2], st[ST_OMEGA + 3], obs_body)
        b0 = channel_inputs(obs_body, u, st, ST_TRIG)  # the previous pose's attitude
        b1 = channel_inputs(obs_body, u, ws, W_TR)
        if kind == 0.0:
            if oc[O_RESTARTING] != 0.0:
                restarting_update(oc, m_chan, m_reg, m_cols, reg_w, st, y, b0, b1, est, ws)
            else:
                gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, ST_OBS + R_SLOTS, y, b0, b1, est, 0, ws)
        elif kind == 1.0:
            eso_update(m_eso, m_cols, st, y, b0, b1, est, ws)
        else:
            fd_update(oc, st, y, est)
    for i in range(6):
        st[ST_YPREV + i] = y[i]
        st[ST_TRIG + i] = ws[W_TR + i]


# ---------------------------------------------------------------- controller

@njit(cache=True, error_model="numpy")
def smc_law(cc, i, e, edot, ref_acc, drag, x2_hat, eta_hat):
    """Required channel input ``b`` and surface ``S`` of channel i (0..5), the corrected-sign law:

    ``S = e + e^{m/n}/alpha + e'^{p/q}/beta``,
    ``b = x1_d'' - A x2_hat - eta_hat - beta q/p e'^{2-p/q}(1 + m/(alpha n) e^{m/n-1}) - k1 S - k2 sat(S, d)``,
    with ``e``, ``e'``, ``x2_hat``, ``eta_hat`` and ``x1_d''`` clipped to ``+-SIGNAL_LIMIT`` first.
    """
    ref_acc = clip(ref_acc, -SIGNAL_LIMIT, SIGNAL_LIMIT)  # huge for a command filter started at a huge attitude
    e = clip(e, -SIGNAL_LIMIT, SIGNAL_LIMIT)
    edot = clip(edot, -SIGNAL_LIMIT, SIGNAL_LIMIT)
    x2_hat = clip(x2_hat, -SIGNAL_LIMIT, SIGNAL_LIMIT)
    eta_hat = clip(eta_hat, -SIGNAL_LIMIT, SIGNAL_LIMIT)
    s = e + odd_power(e, cc[C_EMN + i]) / cc[C_ALPHA + i] + odd_power(edot, cc[C_EPQ + i]) / cc[C_BETA + i]
    kind = cc[C_SMOOTH]
    if kind == 0.0:
        power = odd_power(edot, cc[C_E2PQ + i])
    elif kind == 1.0:
        power = regularised_power(edot, cc[C_E2PQ + i], cc[C_SWIDTH + i])
    else:
        power = implicit_power(edot, cc[C_E2PQ + i], cc[C_PERIOD] * cc[C_QP + i] * (
            1.0 + cc[C_MN + i] * even_power(e, cc[C_EMN1 + i])))
    shaping = cc[C_QP + i] * power * (1.0 + cc[C_MN + i] * even_power(e, cc[C_EMN1 + i]))
    b = ref_acc - drag * x2_hat - eta_hat - shaping - cc[C_K1 + i] * s - cc[C_K2 + i] * sat(s, cc[C_D])
    return b, s


@njit(cache=True, error_model="numpy", inline="always")
def command_filter_step(cc, st, c_phi, c_theta, phi, theta, out, o):
    """Second-order command filter on ``phi_c``, ``theta_c`` (coefficients computed in Python set-up).

    ``fc = cc[C_FILT:C_FILT+11]`` = (p00, p01, p10, p11, a0, a1, b0, b1, w_n^2, 2 zeta w_n, start):
    the linear map ``s_k = Phi s_{k-1} + Gamma0 c_{k-1} + Gamma1 c_k`` of
    :mod:`~quad_gpebo_control.control.command_filter` with ``s = [v, r]``. The first
    call starts at the measured attitude ``phi``, ``theta`` (start = 1) or at the
    command, rate 0. ``out[o:o+6]`` (row-major 3 x 2): values, rates, accelerations
    ``w_n^2 (c - v) - 2 zeta w_n r`` of phi_d, theta_d.
    """
    f = C_FILT
    if st[ST_FILT_ON] == 0.0:
        attitude = cc[f + 10] != 0.0
        v0 = phi if attitude else c_phi
        v1 = theta if attitude else c_theta
        st[ST_FILT], st[ST_FILT + 1] = v0 + 0.0 * c_phi, 0.0 * c_phi
        st[ST_FILT + 2], st[ST_FILT + 3] = v1 + 0.0 * c_theta, 0.0 * c_theta
        st[ST_FILT_ON] = 1.0
    else:
        for j in range(2):
            c = c_phi if j == 0 else c_theta
            cp = st[ST_CPREV + j]
            v, r = st[ST_FILT + 2 * j], st[ST_FILT + 2 * j + 1]
            st[ST_FILT + 2 * j] = cc[f] * v + cc[f + 1] * r + cc[f + 4] * cp + cc[f + 6] * c
            st[ST_FILT + 2 * j + 1] = cc[f + 2] * v + cc[f + 3] * r + cc[f + 5] * cp + cc[f + 7] * c
    st[ST_CPREV], st[ST_CPREV + 1] = c_phi, c_theta
    for j in range(2):
        c = c_phi if j == 0 else c_theta
        v, r = st[ST_FILT + 2 * j], st[ST_FILT + 2 * j + 1]
        out[o + j], out[o + 2 + j] = v, r
        out[o + 4 + j] = cc[f + 8] * (c - v) - cc[f + 9] * r


@njit(cache=True, error_model="numpy", inline="always")
def allocate(cc, body, out):
    """Rotor speeds ``out[0, :4]`` for U ``out[1, :4]``: the paper's inverse mixer, then signed or limited
    square roots."""
    lct = body[B_L] * body[B_CT]
    v0, v1, v2, v3 = out[1, 0] / body[B_CT], out[1, 1] / lct, out[1, 2] / lct, out[1, 3] / body[B_CM]
    w2 = (0.25 * v0 + -_S4 * v1 + _S4 * v2 + 0.25 * v3,
          0.25 * v0 + _S4 * v1 + -_S4 * v2 + 0.25 * v3,
          0.25 * v0 + _S4 * v1 + _S4 * v2 + -0.25 * v3,
          0.25 * v0 + -_S4 * v1 + -_S4 * v2 + -0.25 * v3)
    for i in range(4):
        if cc[C_LIMITED] != 0.0:
            out[0, i] = math.sqrt(clip(w2[i], 0.0, cc[C_WMAX2]))
        else:
            out[0, i] = math.copysign(math.sqrt(abs(w2[i])), w2[i])


@njit(cache=True, error_model="numpy")
def controller_step(cc, tc, ctl_body, st, t, y, est, out, ws):
    """CNFTSM at time ``t`` for pose ``y`` (6), estimate ``est`` (12) (:class:`~..control.cnftsm.Cnftsm`).

    ``out`` (5, 6): rotor speeds (4), U (4), reference (6), reference rate (6), surfaces (6);
    ``ws``: the work vector (:data:`W_SIZE`). The reference is :func:`trajectory` at ``t``.
    """
    trajectory(tc, t, ws, W_REF)
    control_law(cc, ctl_body, st, t, y, est, out, ws)


@njit(cache=True, error_model="numpy")
def control_law(cc, ctl_body, st, t, y, est, out, ws):
    """:func:`controller_step` with the reference at ``t`` already in ``ws[W_REF:W_REF+12]``."""
    ref = W_REF  # ws[ref + 3 row + column]: rows position, velocity, acceleration, yaw triple
    x2, eta = W_X2, W_ETA
    for i in range(6):
        ws[x2 + i], ws[eta + i] = est[i], est[6 + i]
    ok = True
    for m in range(12):
        if not math.isfinite(est[m]):
            ok = False
    if not ok:  # refuse non-finite estimates per channel: backward difference, no compensation
        dt = t - st[ST_LAST_T] if st[ST_HAS_LAST] != 0.0 else 0.0
        for i in range(6):
            diff = (y[i] - st[ST_LAST_Y + i]) / dt if dt > 0.0 else 0.0 * y[i]
            if not math.isfinite(ws[x2 + i]):
                ws[x2 + i] = diff
            if not math.isfinite(ws[eta + i]):
                ws[eta + i] = 0.0
    st[ST_HAS_LAST], st[ST_LAST_T] = 1.0, t
    for i in range(6):
        st[ST_LAST_Y + i] = y[i]
    a = B_DRAG  # ctl_body[a + i]: A_i
    for i in range(3):
        b, s = smc_law(cc, i, y[i] - ws[ref + i], ws[x2 + i] - ws[ref + 3 + i], ws[ref + 6 + i], ctl_body[a + i],
                       ws[x2 + i], ws[eta + i])
        ws[W_UPOS + i] = b
        out[4, i] = s
    # desired thrust and attitude (guards: thrust floor, clipped arcsin argument)
    ux, uy, uz = ws[W_UPOS], ws[W_UPOS + 1], ws[W_UPOS + 2]
    a_z = uz + ctl_body[B_G]
    vz = a_z if a_z >= cc[C_FLOOR] else cc[C_FLOOR]
    norm = math.sqrt(ux * ux + uy * uy + vz * vz)
    spsi, cpsi = math.sin(y[5]), math.cos(y[5])
    phi_c = math.asin(clip((ux * spsi - uy * cpsi) / norm, -1.0, 1.0))
    theta_c = math.atan((ux * cpsi + uy * spsi) / vz)
    att = W_ATT
    command_filter_step(cc, st, phi_c, theta_c, y[3], y[4], ws, att)
    out[1, 0] = ctl_body[B_MASS] * norm
    for i in range(3):
        c = 3 + i
        if i < 2:
            d, dr, da = ws[att + i], ws[att + 2 + i], ws[att + 4 + i]
        else:
            d, dr, da = ws[ref + 9], ws[ref + 10], ws[ref + 11]
        b, s = smc_law(cc, c, y[c] - d, ws[x2 + c] - dr, da, ctl_body[a + c], ws[x2 + c], ws[eta + c])
        out[1, 1 + i] = ctl_body[B_IX + i] * b
        out[4, c] = s
        out[2, c], out[3, c] = d, dr
    for i in range(3):
        out[2, i], out[3, i] = ws[ref + i], ws[ref + 3 + i]
    allocate(cc, ctl_body, out)


# ---------------------------------------------------------------- the closed loop

@njit(cache=True, error_model="numpy")
def reference_table(tc, rate, k0, k1, reft):
    """``reft[k - k0] = trajectory(k / rate)`` for ``k = k0 .. k1`` (the same for every run of a batch)."""
    for k in range(k0, k1 + 1):
        trajectory(tc, k / rate, reft[k - k0], 0)


@njit(cache=True, error_model="numpy")
def run_one(b, k0, k1, lo, plant_body, family, fscale, tscale, fam_gain, oc, m_chan, m_reg, reg_w,
            m_eso, m_cols, obs_body, cc, tc, ctl_body, st, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
            rec_omega, reft, prof):
    """Steps ``k0 .. k1-1`` of run ``b`` (one control period each, ``t_k = k / rate``):

    1. the pose ``y_k`` is measured: the plant's pose, optionally ``latency`` steps
       old, plus noise, rounded; with ``L_ROUNDTRIP`` every conversion the nodes
       make: the observer reads the attitude through the quaternion round trip
       (yaw unwrapped), the controller reads the observer's odometry (pose round
       trip again, velocity through the body twist and back, its own unwrap);
    2. the observer updates with ``y_k`` and the rotor speeds held since ``t_{k-1}``;
    3. the controller computes rotor speeds;
    4. the metric accumulators and (after the step) the divergence checks of a
       monitored run; the plant holds the speeds over ``[t_k, t_{k+1}]``.

    ``reft`` (k1 - k0 + 1, 12): the reference at ``t_k`` for ``k = k0 .. k1``
    (:func:`reference_table`, computed once for the whole batch); ``prof`` (F, k1 - k0, 2 substeps + 1, 2):
    the disturbance profiles at the plant's RK4 stage times (:func:`profile_table`, once for the batch).
    ``rec`` (N, B, 56) receives, if it has rows, per step (layout :data:`REC_FIELDS`):
    state (12), true lumped disturbance (6), x2_hat (6), eta_2_hat (6),
    reference (6), its rate (6), U (4), rotor speeds (4), surfaces (6);
    ``rec_omega`` (N, B, 4), if it has rows, the rotor speeds.
    A monitored run that diverges stops (its row keeps its last good state).
    """
    ws = np.zeros(W_SIZE)
    pws = np.zeros((6, 12))
    y = np.empty(6)
    est = np.empty(12)
    out = np.zeros((5, 6))
    eta_true = np.empty(6)
    rt = np.empty(3)
    omega = np.empty(4)
    xsave = np.empty(12)
    yc = np.empty(6)
    twist = np.empty(6)
    est_c = np.empty(12)
    run_steps(b, k0, k1, lo, plant_body, family, fscale, tscale, fam_gain, oc, m_chan, m_reg, reg_w,
              m_eso, m_cols, obs_body, cc, tc, ctl_body, st, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
              rec_omega, reft, prof, ws, pws, y, est, out, eta_true, rt, omega, xsave, yc, twist, est_c)


@njit(cache=True, error_model="numpy")
def run_steps(b, k0, k1, lo, plant_body, family, fscale, tscale, fam_gain, oc, m_chan, m_reg, reg_w,
              m_eso, m_cols, obs_body, cc, tc, ctl_body, st, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
              rec_omega, reft, prof, ws, pws, y, est, out, eta_true, rt, omega, xsave, yc, twist, est_c):
    """:func:`run_one`'s loop, on :func:`borrowed` views of every array (``run_one`` holds them; scratch: ``ws``
    (:data:`W_SIZE`), ``pws`` (6, 12), ``out`` (5, 6), vectors ``y`` (6), ``est`` (12), ``eta_true`` (6),
    ``rt`` (3), ``omega`` (4), ``xsave`` (12), ``yc`` (6), ``twist`` (6), ``est_c`` (12))."""
    lo, plant_body, fam_gain = borrowed(lo), borrowed(plant_body), borrowed(fam_gain)
    oc, m_chan, m_reg, reg_w, m_eso = borrowed(oc), borrowed(m_chan), borrowed(m_reg), borrowed(reg_w), \
        borrowed(m_eso)
    m_cols = borrowed(m_cols)
    obs_body, cc, tc, ctl_body, st = borrowed(obs_body), borrowed(cc), borrowed(tc), borrowed(ctl_body), borrowed(st)
    quanta, std, noise, hist, metrics = borrowed(quanta), borrowed(std), borrowed(noise), borrowed(hist), \
        borrowed(metrics)
    rec, rec_omega, reft, prof = borrowed(rec), borrowed(rec_omega), borrowed(reft), borrowed(prof)
    ws, pws, y, est, out, eta_true = borrowed(ws), borrowed(pws), borrowed(y), borrowed(est), borrowed(out), \
        borrowed(eta_true)
    rt, omega, xsave, yc, twist, est_c = borrowed(rt), borrowed(omega), borrowed(xsave), borrowed(yc), \
        borrowed(twist), borrowed(est_c)
    rate, period, substeps = lo[L_RATE], lo[L_PERIOD], int(lo[L_SUBSTEPS])
    x = st[ST_X:ST_X + 12]
    monitor = lo[L_MONITOR] != 0.0
    nrec = rec.shape[0]
    nrec_omega = rec_omega.shape[0]
    for k in range(k0, k1):
        if monitor and metrics[M_ALIVE] == 0.0:
            return
        t = k / rate
        # 1. measurement
        measure(lo, x, k, latency, std, noise, k - noise_k0, quanta, hist, y)
        nodes = lo[L_ROUNDTRIP] != 0.0
        if nodes:  # the observer node reads the pose message: quaternion round trip, yaw unwrapped
            quaternion_round_trip(y[3], y[4], y[5], rt)
            y[3], y[4] = rt[0], rt[1]
            y[5] = unwrap(rt[2], st[ST_PSI_PREV]) if st[ST_HAS_PSI] != 0.0 else rt[2]
            st[ST_PSI_PREV], st[ST_HAS_PSI] = y[5], 1.0
        # 2. observer, 3. controller (the reference at t_k from the batch's table)
        observer_stage(oc, m_chan, m_reg, reg_w, m_eso, m_cols, obs_body, st, y, est, ws)
        for i in range(12):
            ws[W_REF + i] = reft[k - k0, i]
        if nodes:  # the controller node reads the odometry: pose round trip, body twist back to Euler rates
            quaternion_round_trip(y[3], y[4], y[5], rt)
            for i in range(3):
                yc[i] = y[i]
                yc[3 + i] = rt[i]
            body_twist(st, ST_TRIG, est, twist)  # the trig of y, from the observer stage
            core_velocity(yc, twist, est_c)
            for i in range(6, 12):
                est_c[i] = est[i]
            yc[5] = unwrap(rt[2], st[ST_CPSI_PREV]) if st[ST_HAS_CPSI] != 0.0 else rt[2]
            control_law(cc, ctl_body, st, t, yc, est_c, out, ws)
            st[ST_CPSI_PREV], st[ST_HAS_CPSI] = yc[5], 1.0
        else:
            control_law(cc, ctl_body, st, t, y, est, out, ws)
        for i in range(4):
            omega[i] = out[0, i]
        if nrec:
            r = rec[k, b]
            for i in range(12):
                r[i] = x[i]
            now = prof[family, k - k0, 0]  # the profiles at t_k
            ext = scaled_values(fam_gain, family, fscale, tscale, now[0], now[1])
            lumped_disturbance(plant_body, x, ext, eta_true)
            for i in range(6):
                r[12 + i] = eta_true[i]
                r[18 + i] = est[i]
                r[24 + i] = est[6 + i]
                r[30 + i] = out[2, i]
                r[36 + i] = out[3, i]
                r[50 + i] = out[4, i]
            for i in range(4):
                r[42 + i] = out[1, i]
                r[46 + i] = omega[i]
        if nrec_omega:
            for i in range(4):
                rec_omega[k, b, i] = omega[i]
        # 4. metrics of this step (before the plant moves)
        if monitor:
            late = k >= lo[L_K_LATE]
            for i in range(3):
                e = x[i] - metrics[M_REF + i]
                e2 = e * e
                metrics[M_SQ + i] = metrics[M_SQ + i] + e2
                metrics[M_AB + i] = metrics[M_AB + i] + abs(e)
                if late:
                    metrics[M_SQ_LATE + i] = metrics[M_SQ_LATE + i] + e2
                    metrics[M_PEAK + i] = max(metrics[M_PEAK + i], abs(e))
            if late:
                metrics[M_N_LATE] += 1.0
            for i in range(12):
                xsave[i] = x[i]
        for i in range(4):
            st[ST_OMEGA + i] = omega[i]
        plant_step(plant_body, x, omega, period, substeps, lo[L_PLANT_LIMITED] != 0.0, lo[L_WMAX], prof, k - k0,
                   fam_gain, family, fscale, tscale, pws)
        if monitor:
            t1 = (k + 1) / rate
            total = 0.0
            for i in range(12):
                total = total + x[i]
            reason = 0.0
            if not math.isfinite(total):
                reason = 1.0
            elif not (abs(x[3]) <= lo[L_ATT_LIMIT] and abs(x[4]) <= lo[L_ATT_LIMIT]):
                reason = 2.0
            else:  # p_d(t_{k+1}), the table's next row
                d0, d1, d2 = x[0] - reft[k + 1 - k0, 0], x[1] - reft[k + 1 - k0, 1], x[2] - reft[k + 1 - k0, 2]
                if not d0 * d0 + d1 * d1 + d2 * d2 <= lo[L_POS_LIMIT2]:
                    reason = 3.0
            if reason != 0.0:
                metrics[M_ALIVE], metrics[M_REASON], metrics[M_T_DIVERGED] = 0.0, reason, t1
                for i in range(12):
                    x[i] = xsave[i]  # frozen at the last good state
                return
            for i in range(3):
                metrics[M_REF + i] = reft[k + 1 - k0, i]


def _batch_kernel(parallel: bool):
    """The batch kernel: :func:`run_one` for every run (rows of the per-run arrays); ``parallel``: runs spread
    over numba's threads (``prange``), else one after the other (``prange`` is ``range`` then).

    One body compiled twice, :func:`run_serial` and :func:`run_parallel` (each its own name, so their cache
    entries stay apart).
    """

    def run(k0, k1, lo, plant_body, family, fscale, tscale, fam_tab, fam_n, fam_gain, oc, m_chan, m_reg, reg_w,
            m_eso, m_cols, obs_body, cc, tc, ctl_body, state, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
            rec_omega):
        reft = np.empty((k1 - k0 + 1, 12))
        reference_table(tc, lo[L_RATE], k0, k1, reft)
        substeps = int(lo[L_SUBSTEPS])
        prof = np.empty((fam_tab.shape[0], k1 - k0, 2 * substeps + 1, 2))
        profile_table(fam_tab, fam_n, lo[L_PERIOD], substeps, k0, k1, prof)
        for b in prange(state.shape[0]):
            run_one(b, k0, k1, lo, plant_body[b], family[b], fscale[b], tscale[b], fam_gain, oc,
                    m_chan, m_reg, reg_w, m_eso, m_cols, obs_body, cc, tc, ctl_body, state[b], quanta, std[b],
                    latency[b], noise[b], noise_k0, hist[b], metrics[b], rec, rec_omega, reft, prof)

    run.__name__ = run.__qualname__ = "run_parallel" if parallel else "run_serial"
    run.__doc__ = (":func:`run_one` for every run, runs spread over numba's threads (``prange``)." if parallel
                   else ":func:`run_one` for every run (rows of the per-run arrays), one after the other.")
    return njit(cache=True, error_model="numpy", parallel=parallel)(run)


run_serial = _batch_kernel(False)
run_parallel = _batch_kernel(True)
