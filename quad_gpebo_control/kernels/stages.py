"""One step per call: the compiled observer stage and controller, as the nodes use them.

:class:`CompiledObserverStage` and :class:`CompiledController` hold one run's
kernel state row and call the same kernels as the offline loop
(:func:`.core.observer_stage`, :func:`.core.controller_step`), so a lockstep
run through the nodes steps exactly the offline arithmetic.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..control.cnftsm import ControlOutput
from ..observers.base import Estimate
from . import core
from .program import arrays_of_observer, body_of, controller_arrays

__all__ = ["CompiledObserverStage", "ObserverStage", "CompiledController"]


class _Observed:
    """The stage's observer object; ``set_gains`` also refreshes the kernel's coefficients."""

    def __init__(self, observer, stage: "CompiledObserverStage"):
        object.__setattr__(self, "_obj", observer)
        object.__setattr__(self, "_stage", stage)

    def __getattr__(self, name):
        if name.startswith("__"):  # (copy / pickle probe a bare instance for these: not the observer's)
            raise AttributeError(name)
        return getattr(object.__getattribute__(self, "_obj"), name)

    def set_gains(self, *gains) -> None:
        self._obj.set_gains(*gains)
        self._stage._arrays = arrays_of_observer(self._obj)


class CompiledObserverStage:
    """An observer fed with pose and rotor speeds, as the observer node feeds it (compiled).

    ``observer`` (from :func:`~quad_gpebo_control.observers.make_observer`)
    supplies the set-up; ``body`` is the observer's nominal model (its ``motor_time_constant`` the motor
    model of ``rotor_speeds: 'modelled'``); ``rotor_speeds`` is ``observer.rotor_speeds``
    (:func:`.core.rotor_input`).
    """

    def __init__(self, observer, body, rotor_speeds: str = "command"):
        self.observer = _Observed(observer, self)
        self.body = body
        self._arrays = arrays_of_observer(observer)
        self._body = body_of(body)
        self.rotor_speeds = rotor_speeds
        self._source = core.ROTOR_SOURCE_CODES[rotor_speeds]
        self._period = float(observer.period)
        self.state = np.zeros(core.STATE_SIZE)
        self._est = np.zeros(12)
        self._ws = np.zeros(core.W_SIZE)
        self.y_prev = None

    def step(self, y, omega_prev, measured=None) -> Estimate:
        """Estimate at pose ``y`` (6); ``omega_prev`` (4) is the command sent at the previous pose (None: reset),
        ``measured`` (4) the rotors' speeds at this pose (``rotor_speeds: 'measured'`` only)."""
        st = self.state
        if self.y_prev is None or omega_prev is None:
            st[core.ST_STARTED] = 0.0
        else:
            if self._source == core.ROTOR_SOURCE_CODES["measured"] and measured is None:
                raise ValueError("observer.rotor_speeds 'measured': step() needs the rotors' measured speeds")
            core.rotor_input(self._source, self._body, self._period, st, np.asarray(omega_prev, dtype=float),
                             np.asarray(omega_prev if measured is None else measured, dtype=float))
        oc, m_chan, m_reg, reg_w, m_eso, m_cols = self._arrays
        core.observer_stage(oc, m_chan, m_reg, reg_w, m_eso, m_cols, self._body, st, np.array(y, dtype=float),
                            self._est, self._ws)
        self.y_prev = y
        e = self._est.tolist()
        return Estimate(velocity=e[:6], disturbance=e[6:])

    def warm(self) -> None:
        """Compile, or load from numba's cache, every kernel :meth:`step` and :meth:`adaptation_rates` call, on a
        copy (this stage's state is untouched). A node calls it at start-up: the first calls otherwise cost
        ~20 ms with a warm cache and seconds with a stale one, inside the first steps of a real-time run."""
        scratch, y, omega = copy.deepcopy(self), [0.0] * 6, [0.0] * 4
        scratch.step(y, None)
        scratch.step(y, omega, omega)
        scratch.adaptation_rates()

    def adaptation_rates(self) -> np.ndarray:
        """``gamma Delta^2`` [1/s] per channel (6) of the serving ARGPEBO (0 for the other kinds): the
        adaptation-health counter's input (:class:`~quad_gpebo_control.observers.gpebo.AdaptationHealth`).
        One array, overwritten by the next call; :attr:`lowest_rate` is the smallest of them (NaN if one is)."""
        if not hasattr(self, "_rates"):
            self._rates = np.zeros(6)
        self.lowest_rate = core.adaptation_rates(self._arrays[0], self.state, self._rates)
        return self._rates


class CompiledController:
    """:class:`~..control.cnftsm.Cnftsm` compiled: the same constructor (params, nominal body, period) and
    ``update``, the law computed by :func:`.core.controller_step` with the same guards."""

    def __init__(self, params, body, period: float | None = None):
        from ..control.trajectories import make_trajectory

        if period is not None and period != 1.0 / params.control_rate:
            raise ValueError("the compiled controller runs at 1/control_rate")
        self.params = params
        self.body = body
        self._body = body_of(body)
        self.cc, self.tc = controller_arrays(params)
        self._trajectory = make_trajectory(params.trajectory)
        self.state = np.zeros(core.STATE_SIZE)
        self._out = np.zeros((5, 6))
        self._ws = np.zeros(core.W_SIZE)

    def set_gains(self, params) -> None:
        """Gains that may change at run time (validated by the caller); the trajectory is kept."""
        self.params = params
        self.cc, _ = controller_arrays(params)

    def _use_trajectory(self, traj) -> None:
        self._trajectory = traj
        p = traj.params
        self.tc = controller_arrays(_with_trajectory(self.params, p))[1]

    trajectory = property(lambda self: self._trajectory, _use_trajectory,
                          doc="A :func:`~..control.trajectories.make_trajectory` callable (its ``.params`` are "
                              "compiled when it is set).")

    def reference(self, t: float):
        return self._trajectory(t)

    def warm(self) -> None:
        """Compile, or load from numba's cache, the kernel :meth:`update` calls, on a copy (as
        :meth:`CompiledObserverStage.warm`)."""
        copy.deepcopy(self).update(0.0, [0.0] * 6, Estimate(velocity=[0.0] * 6, disturbance=[0.0] * 6))

    def update(self, t: float, y, estimate: Estimate) -> ControlOutput:
        """Rotor speeds for measured pose ``y`` (6) and observer ``estimate`` at time ``t``."""
        values = list(estimate.velocity) + list(estimate.disturbance)
        est = np.array(values, dtype=float)
        core.controller_step(self.cc, self.tc, self._body, self.state, float(t), np.array(y, dtype=float), est,
                             self._out, self._ws)
        o = self._out.tolist()
        fallback = None
        if not math.isfinite(sum(values)):  # which channels the law refused (non-finite estimates)
            fallback = [not (math.isfinite(values[i]) and math.isfinite(values[6 + i])) for i in range(6)]
        return ControlOutput(omega=o[0][:4], u=o[1][:4], reference=o[2], reference_rate=o[3], surface=o[4],
                             fallback=fallback)


def _with_trajectory(params, trajectory):
    import dataclasses

    return dataclasses.replace(params, trajectory=trajectory)


ObserverStage = CompiledObserverStage
"""The observer stage the observer node and the bag evaluation step (the offline loop's kernel, one call a step)."""
