"""Plant kernels: the rigid body (the core's equations of :mod:`quad_gpebo_control.model`), RK4 with the input
held, the disturbance piece tables, and the measurement as the nodes see it (round trips, noise, latency)."""

from __future__ import annotations

import math

from numba import njit

from ..frames import (
    _rates_to_body, _rates_to_euler, attitude_trig as trig_of, body_to_world, quaternion_round_trip as round_trip,
    world_to_body)
from ..model import (
    accelerations, channel_inputs as channel_inputs_of, coupling_coefficients, drag_coefficients, lumped_disturbance
    as lumped_of, motor_decay, motor_step, rotor_mix)
from ..numerics import clip
from . import support  # noqa: F401  (libm bound, the core's equations registered: before any kernel)
from .layout import (
    B_CM, B_COUP, B_CT, B_DRAG, B_G, B_IX, B_IY, B_IZ, B_KC, B_KT, B_L, B_MASS, B_TAU, L_DELAYED, L_NOISY, L_QUANTISED,
    P_K1, P_K2, P_K3, P_K4, P_TMP, P_X)

__all__ = [
    'body_row', 'mixer', 'piece_value', 'piecewise', 'scaled_values', 'profile_table', 'derivative', 'drag_of',
    'coupling_of', 'plant_step', 'lumped_disturbance', 'attitude_trig', 'trig_at', 'channel_inputs',
    'quaternion_round_trip', 'body_twist', 'core_velocity', 'standard_normal_into', 'measure']


# ---------------------------------------------------------------- plant

@njit(cache=True, error_model="numpy")
def body_row(mass, gravity, ix, iy, iz, arm, k_t, k_c, c_t, c_m, tau_m, out):
    """Model coefficients and ``A_i``, the gyroscopic coupling, the motor time constant
    (:class:`quad_gpebo_control.model.RigidBody`)."""
    out[B_TAU] = tau_m
    out[B_MASS], out[B_G], out[B_IX], out[B_IY], out[B_IZ] = mass, gravity, ix, iy, iz
    out[B_L], out[B_KT], out[B_KC], out[B_CT], out[B_CM] = arm, k_t, k_c, c_t, c_m
    drag = drag_coefficients(mass, ix, iy, iz, arm, k_t, k_c)
    for j in range(6):
        out[B_DRAG + j] = drag[j]
    out[B_COUP], out[B_COUP + 1], out[B_COUP + 2] = coupling_coefficients(ix, iy, iz)


@njit(cache=True, error_model="numpy")
def mixer(w1, w2, w3, w4, body):
    """Rotor speeds -> (U1, U2, U3, U4) for a body row (:func:`quad_gpebo_control.model.rotor_mix`)."""
    return rotor_mix(w1, w2, w3, w4, body[B_L], body[B_CT], body[B_CM])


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
    vx, vy, vz, p, q, r = xs[xr, 6], xs[xr, 7], xs[xr, 8], xs[xr, 9], xs[xr, 10], xs[xr, 11]
    acc = accelerations(xs[xr, 3], xs[xr, 4], xs[xr, 5], vx, vy, vz, p, q, r, a[0], a[1], a[2], a[3], drag_of(body),
                        coupling_of(body), body[B_G], ext)
    o = orow
    out[o, 0], out[o, 1], out[o, 2], out[o, 3], out[o, 4], out[o, 5] = vx, vy, vz, p, q, r
    out[o, 6], out[o, 7], out[o, 8], out[o, 9], out[o, 10], out[o, 11] = acc


@njit(cache=True, error_model="numpy", inline="always")
def drag_of(body):
    """``A_i`` (6-tuple) of a body row."""
    return (body[B_DRAG], body[B_DRAG + 1], body[B_DRAG + 2], body[B_DRAG + 3], body[B_DRAG + 4], body[B_DRAG + 5])


@njit(cache=True, error_model="numpy", inline="always")
def coupling_of(body):
    """The gyroscopic coupling coefficients (3-tuple) of a body row."""
    return body[B_COUP], body[B_COUP + 1], body[B_COUP + 2]


@njit(cache=True, error_model="numpy", inline="always")
def _inputs(body, w0, w1, w2, w3):
    """``(U1/m, U2/I_x, U3/I_y, U4/I_z)`` of rotor speeds w0..w3 (what :func:`derivative` takes)."""
    u = mixer(w0, w1, w2, w3, body)
    return u[0] / body[B_MASS], u[1] / body[B_IX], u[2] / body[B_IY], u[3] / body[B_IZ]


@njit(cache=True, error_model="numpy", inline="always")
def _motor_inputs(body, w, c, decay):
    """:func:`_inputs` at the motors' speeds ``motor_step(w_i, c_i, decay)`` (4-tuples ``w``, ``c``)."""
    return _inputs(body, motor_step(w[0], c[0], decay), motor_step(w[1], c[1], decay),
                   motor_step(w[2], c[2], decay), motor_step(w[3], c[3], decay))


@njit(cache=True, error_model="numpy", inline="always")
def plant_step(body, x, rotors, omega, period, substeps, limited, wmax, prof, kk, fam_gain, family, fscale, tscale,
               ws):
    """Hold ``omega`` over ``[t_k, t_{k+1}]``: ``substeps`` classical RK4 steps of x in place.

    The disturbance is evaluated at the RK4 stage times: ``prof[family, kk]``
    holds the profile values there (:func:`profile_table` of step k), scaled
    per run (:func:`scaled_values`). In limited mode the rotor speeds are
    clipped to ``[0, w_max]`` first. ``rotors`` (4, in place): the rotors' speeds; with a motor time
    constant (``body[B_TAU] > 0``) the motors' state, stepped exactly under the held command and seen by the
    RK4 stages at their times (:class:`quad_sim.plant.Plant`); instant rotors (0): the command.
    ``ws`` is a (>= 6, 12) work array: rows ``P_X`` (the state being integrated), ``P_K1 .. P_K4`` (slopes),
    ``P_TMP`` (stage state).
    """
    if limited:
        c = (clip(omega[0], 0.0, wmax), clip(omega[1], 0.0, wmax), clip(omega[2], 0.0, wmax),
             clip(omega[3], 0.0, wmax))
    else:
        c = (omega[0], omega[1], omega[2], omega[3])
    tau = body[B_TAU]
    h = period / substeps
    instant = tau == 0.0
    a0 = am = a1 = _inputs(body, c[0], c[1], c[2], c[3]) if instant else (0.0, 0.0, 0.0, 0.0)
    half = motor_decay(0.5 * h, tau)
    full = motor_decay(h, tau)
    row = prof[family, kk]
    for j in range(12):
        ws[P_X, j] = x[j]
    d1 = scaled_values(fam_gain, family, fscale, tscale, row[0, 0], row[0, 1])
    for i in range(substeps):
        d0 = d1
        dm = scaled_values(fam_gain, family, fscale, tscale, row[2 * i + 1, 0], row[2 * i + 1, 1])
        d1 = scaled_values(fam_gain, family, fscale, tscale, row[2 * i + 2, 0], row[2 * i + 2, 1])
        if not instant:  # the motors' exact speeds at the stage times (quad_sim.plant.Plant._motor_inputs)
            w = (rotors[0], rotors[1], rotors[2], rotors[3])
            a0 = _inputs(body, w[0], w[1], w[2], w[3])
            am = _motor_inputs(body, w, c, half)
            a1 = _motor_inputs(body, w, c, full)
            for j in range(4):
                rotors[j] = motor_step(w[j], c[j], full)
        derivative(body, ws, P_X, a0, d0, ws, P_K1)
        for j in range(12):
            ws[P_TMP, j] = ws[P_X, j] + 0.5 * h * ws[P_K1, j]
        derivative(body, ws, P_TMP, am, dm, ws, P_K2)
        for j in range(12):
            ws[P_TMP, j] = ws[P_X, j] + 0.5 * h * ws[P_K2, j]
        derivative(body, ws, P_TMP, am, dm, ws, P_K3)
        for j in range(12):
            ws[P_TMP, j] = ws[P_X, j] + h * ws[P_K3, j]
        derivative(body, ws, P_TMP, a1, d1, ws, P_K4)
        for j in range(12):
            ws[P_X, j] = ws[P_X, j] + (h / 6.0) * (ws[P_K1, j] + 2.0 * (ws[P_K2, j] + ws[P_K3, j]) + ws[P_K4, j])
    for j in range(12):
        x[j] = ws[P_X, j]
    if instant:
        for j in range(4):
            rotors[j] = c[j]


@njit(cache=True, error_model="numpy")
def lumped_disturbance(body, x, ext, out):
    """The paper's eta_2 (:func:`quad_gpebo_control.model.lumped_disturbance`) into ``out`` (6)."""
    out[0], out[1], out[2], out[3], out[4], out[5] = lumped_of(ext, x[9], x[10], x[11], coupling_of(body))


@njit(cache=True, error_model="numpy", inline="always")
def attitude_trig(phi, theta, psi, tr, o):
    """``tr[o:o+6]`` = :func:`quad_gpebo_control.frames.attitude_trig`."""
    tr[o], tr[o + 1], tr[o + 2], tr[o + 3], tr[o + 4], tr[o + 5] = trig_of(phi, theta, psi)


@njit(cache=True, error_model="numpy", inline="always")
def trig_at(tr, o):
    """The 6-tuple ``tr[o:o+6]`` (:func:`attitude_trig`)."""
    return tr[o], tr[o + 1], tr[o + 2], tr[o + 3], tr[o + 4], tr[o + 5]


@njit(cache=True, error_model="numpy", inline="always")
def channel_inputs(body, u, tr, o):
    """Known input ``b_i`` of each channel (6-tuple, :func:`quad_gpebo_control.model.channel_inputs`).

    ``u`` = (U1..U4); ``tr[o:o+6]``: :func:`attitude_trig` of the attitude.
    """
    return channel_inputs_of(u[0], u[1], u[2], u[3], trig_at(tr, o), body[B_MASS], body[B_G], body[B_IX],
                             body[B_IY], body[B_IZ])


# ---------------------------------------------------------------- measurement as the nodes see it

@njit(cache=True, error_model="numpy")
def quaternion_round_trip(phi, theta, psi, out):
    """:func:`quad_gpebo_control.frames.quaternion_round_trip` into ``out`` (3): the attitude a node reads."""
    out[0], out[1], out[2] = round_trip(phi, theta, psi)


@njit(cache=True, error_model="numpy", inline="always")
def body_twist(tr, o, velocity, out):
    """``(R^T v, p, q, r)`` from the core's velocity (the observer node's odometry twist,
    :func:`quad_gpebo_control.frames.body_twist`); ``tr[o:o+6]``: the pose's :func:`attitude_trig`."""
    trig = trig_at(tr, o)
    out[0], out[1], out[2] = world_to_body(trig, velocity)
    out[3], out[4], out[5] = _rates_to_body(trig[0], trig[1], trig[2], trig[3], velocity[3], velocity[4],
                                            velocity[5])


@njit(cache=True, error_model="numpy")
def core_velocity(pose, twist, out):
    """World velocity + Euler rates from a body twist at ``pose`` (the controller node's reading,
    :func:`quad_gpebo_control.frames.world_velocity`)."""
    trig = trig_of(pose[3], pose[4], pose[5])
    out[0], out[1], out[2] = body_to_world(trig, twist)
    out[3], out[4], out[5] = _rates_to_euler(trig[0], trig[1], trig[2], trig[3], twist[3], twist[4], twist[5])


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


