"""The simulated plant: the model integrated with RK4, input held over each period.

The controller's rotor speeds are held constant over one control period
``1/control_rate`` (zero-order hold, as an ESC holds a command until the next),
clipped to the rotor limits; the state is integrated with ``integration_substeps``
classical RK4 steps per period, the external disturbance evaluated at the RK4 stage times.

Motors (``model.motor_time_constant`` tau_m > 0): the rotors' speeds are a state
of their own, the lag of :mod:`quad_gpebo_control.model` stepped exactly under the held
command (:func:`~quad_gpebo_control.model.motor_step`), and the RK4 stages of the body see
the rotors' exact speeds at the stage times ``t``, ``t + h/2``, ``t + h``. Exact for
any ``h / tau_m`` (RK4 of the lag itself would be unstable beyond 2.79, i.e. below
tau_m = 0.36 ms at 1 kHz). The motors start at the hover speed (clipped to the
limits), as RotorPy's. tau_m = 0: the paper's instant rotors, by an explicit branch
(the held command, one mixer per period, the same bits as before the motor model).
"""

from __future__ import annotations

import copy
import math

import numpy as np

from quad_gpebo_control.errors import DivergedError
from quad_gpebo_control.model import RigidBody, mixer, motor_decay, motor_step
from quad_gpebo_control.numerics import Value, clip

from .disturbances import ExternalDisturbance

__all__ = ["Plant"]


class Plant:
    """One quadcopter, or a batch of B stepping together.

    Parameters
    ----------
    body : RigidBody
        The true model (floats, or (B,) arrays for one model per run).
    disturbance : ExternalDisturbance
        F_d, tau_d as functions of time (accelerations).
    period : float
        Control period [s]: the input is held this long per :meth:`step`.
    substeps : int
        RK4 steps per period.
    initial_state : 12 values (floats, or (B,) arrays)
    batch : int or None
        None: one run, components are floats. B: components are (B,) arrays.
    rotor_limits : (low, high) or None
        Physical rotor speed range [rad/s] in actuator-limits mode; ``None``
        for signed (reversible) rotors.
    compiled : bool
        True: each :meth:`step` is the compiled kernel of the offline loop
        (:func:`quad_gpebo_control.kernels.core.plant_step`, the same bits), which needs one run
        (``batch=None``), a low rotor limit of 0 and an
        :class:`~.disturbances.ExternalDisturbance` of piece tables; anything else is refused with
        ``ValueError``. False (default): the float/array code below (batches, any callable disturbance).
    """

    def __init__(self, body: RigidBody, disturbance: ExternalDisturbance, period: float, substeps: int = 1,
                 initial_state=None, batch: int | None = None, rotor_limits: tuple[float, float] | None = None,
                 compiled: bool = False):
        self.body = body
        self.compiled = bool(compiled)
        if self.compiled and batch is not None:
            raise ValueError(f"Plant(compiled=True) steps one run: batch must be None, got {batch}")
        if self.compiled and rotor_limits is not None and rotor_limits[0] != 0.0:
            raise ValueError(f"Plant(compiled=True) clips rotor speeds to [0, max]: rotor_limits[0] must be 0, got "
                             f"{rotor_limits[0]}")
        self.disturbance = disturbance
        self.period = float(period)
        self.substeps = int(substeps)
        self.rotor_limits = rotor_limits
        init = [0.0] * 12 if initial_state is None else list(initial_state)
        if batch is None:
            self.state: list[Value] = [float(v) for v in init]
        else:
            self.state = [np.array(np.broadcast_to(np.asarray(v, dtype=float), (batch,))) for v in init]
        self._ws = np.zeros((10, 12))
        self._prof = np.zeros((1, 1, 2 * self.substeps + 1, 2))  # this step's disturbance profiles
        self.tau_m = float(body.motor_time_constant)
        # what the rotors turn at (instant rotors: the held command; motors: their state, from hover)
        self.rotor_speeds: list[Value] = [0.0] * 4 if self.tau_m == 0.0 else self.apply_limits(
            [body.hover_speed()] * 4)
        self.k = 0  # periods stepped; time is k * period (no accumulated rounding)
        self.t = 0.0

    @property
    def disturbance(self):
        return self._disturbance

    @disturbance.setter
    def disturbance(self, value) -> None:
        self._disturbance = value
        self._kernel = None
        if self.compiled:
            if not isinstance(value, ExternalDisturbance):
                raise ValueError(f"Plant(compiled=True) needs an ExternalDisturbance of piece tables as disturbance, "
                                 f"got {type(value).__name__}")
            from quad_gpebo_control.kernels.program import body_of, disturbance_table

            try:
                self._kernel = (body_of(self.body), *disturbance_table(value))
            except TypeError as err:  # a piece the kernel does not know
                raise ValueError(f"Plant(compiled=True): disturbance: {err}") from None

    def apply_limits(self, omega) -> list[Value]:
        """Rotor speeds the hardware realises (clipped in actuator-limits mode)."""
        if self.rotor_limits is None:
            return list(omega)
        return [clip(w, *self.rotor_limits) for w in omega]

    def pose(self) -> list[Value]:
        """The measurement: position and Euler angles (6). No velocity."""
        return self.state[:6]

    def lumped_disturbance(self) -> list[Value]:
        """True eta_2 at the current state and time (6)."""
        return self.body.lumped_disturbance(self.state, self.disturbance(self.t))

    def step(self, omega) -> list[Value]:
        """Hold rotor speeds ``omega`` (4) for one period; return the new state.

        Raises :class:`~quad_gpebo_control.errors.DivergedError` when a single
        run's state leaves the float range (a batch's arrays carry NaN instead,
        and the Monte Carlo runner masks that run).
        """
        command = self.apply_limits(omega)
        if self._kernel is not None:
            return self._step_compiled(omega)
        h = self.period / self.substeps
        if self.tau_m == 0.0:  # instant rotors: the held command
            self.rotor_speeds = command
            u = mixer(command, self.body)
            inputs = [(u, u, u)] * self.substeps
        else:
            inputs = self._motor_inputs(command, h)
        f = self.body.derivative
        x = self.state
        try:
            x = self._integrate(x, inputs, h, f)
        except (ValueError, OverflowError) as err:  # math.sin(inf) etc.: one run's state left the float range
            raise DivergedError(f"the simulated vehicle diverged at t = {self.t:g} s: {err}") from None
        self.k += 1
        self.state, self.t = x, self.k * self.period
        return x

    def _motor_inputs(self, command, h: float) -> list[tuple]:
        """U at each substep's RK4 stage times (start, middle, end) from the motors' exact response to the held
        ``command``; the motors' state advanced to the end of the period."""
        half, full = motor_decay(0.5 * h, self.tau_m), motor_decay(h, self.tau_m)
        w = self.rotor_speeds
        inputs = []
        for _ in range(self.substeps):
            mid = [motor_step(a, c, half) for a, c in zip(w, command)]
            end = [motor_step(a, c, full) for a, c in zip(w, command)]
            inputs.append((mixer(w, self.body), mixer(mid, self.body), mixer(end, self.body)))
            w = end
        self.rotor_speeds = w
        return inputs

    def warm(self) -> None:
        """Compile, or load from numba's cache, the compiled step's kernels, on a copy (this plant is untouched):
        the plant node calls it at start-up, so that the first real-time tick does not pay for it (~10 ms with
        a warm cache, seconds with a stale one). Nothing to do for the float/array code."""
        if self._kernel is not None:
            copy.deepcopy(self).step([self.body.hover_speed()] * 4)

    def _step_compiled(self, omega) -> list[Value]:
        from quad_gpebo_control.kernels import core

        body, tab, n, gain = self._kernel
        x = np.array(self.state, dtype=float)
        rotors = np.array(self.rotor_speeds, dtype=float)
        limited = self.rotor_limits is not None
        core.profile_table(tab, n, self.period, self.substeps, self.k, self.k + 1, self._prof)
        core.plant_step(body, x, rotors, np.asarray(omega, dtype=float), self.period, self.substeps, limited,
                        self.rotor_limits[1] if limited else 0.0, self._prof, 0, gain, 0, 1.0, 1.0, self._ws)
        self.rotor_speeds = rotors.tolist()
        state = x.tolist()
        if not math.isfinite(sum(state)):
            raise DivergedError(f"the simulated vehicle diverged at t = {self.t:g} s: its state left the float range")
        self.k += 1
        self.state, self.t = state, self.k * self.period
        return state

    def _integrate(self, x, inputs, h, f):
        """``substeps`` RK4 steps of ``f`` from ``x``; ``inputs[i]`` = U at substep i's start, middle and end."""
        d1 = self.disturbance(self.t)
        for i in range(self.substeps):
            t0 = self.t + i * h
            d0, dm, d1 = d1, self.disturbance(t0 + 0.5 * h), self.disturbance(t0 + h)
            u0, um, u1 = inputs[i]
            k1 = f(x, u0, d0)
            k2 = f([a + 0.5 * h * b for a, b in zip(x, k1)], um, dm)
            k3 = f([a + 0.5 * h * b for a, b in zip(x, k2)], um, dm)
            k4 = f([a + h * b for a, b in zip(x, k3)], u1, d1)
            x = [a + (h / 6.0) * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)]
        return x
