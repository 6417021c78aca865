"""Observers sharing one contract (:class:`~.base.Observer`): GPEBO, ESO, none."""

from __future__ import annotations

from .base import Estimate, LinearStep, Observer
from .eso import Eso
from .finite_difference import FiniteDifference
from .gpebo import Gpebo
from .restarting import RestartingGpebo

__all__ = ["Estimate", "Observer", "LinearStep", "Gpebo", "RestartingGpebo", "Eso", "FiniteDifference",
           "make_observer", "OBSERVER_KINDS", "OBSERVER_CODES"]

OBSERVER_KINDS = {"gpebo": Gpebo, "eso": Eso, "none": FiniteDifference}
OBSERVER_CODES = {kind: code for code, kind in enumerate(OBSERVER_KINDS)}
"""The integer code of each observer kind in compiled code (the kernels, the continuous loop): 0 gpebo, 1 eso,
2 none."""


def make_observer(params, drag, period: float | None = None) -> Observer:
    """The observer chosen by ``params.kind`` (an ObserverParams).

    ``gpebo`` with ``gpebo.restart_period > 0`` gives the long-flight
    :class:`~.restarting.RestartingGpebo` (same contract).
    """
    period = 1.0 / params.control_rate if period is None else period
    if params.kind == "gpebo" and params.gpebo.restart_period > 0.0:
        return RestartingGpebo(drag, params.gpebo, period)
    sub = {"gpebo": params.gpebo, "eso": params.eso, "none": None}[params.kind]
    return OBSERVER_KINDS[params.kind](drag, sub, period)


def gains_of(params):
    """The run-time tunable gains of the chosen observer, as ``set_gains`` takes them."""
    if params.kind == "gpebo":
        return (params.gpebo.gamma, params.gpebo.rho)
    if params.kind == "eso":
        return (params.eso.bandwidth,)
    return ()
