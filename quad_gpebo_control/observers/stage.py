"""The observer stage: an observer fed with the pose and the rotor speeds, one step per control period.

At ``t_k`` the stage takes the measured pose ``y_k`` and the rotor speeds
held over ``[t_{k-1}, t_k]`` and returns the estimate (velocities and lumped
disturbances); the offline loop (:mod:`quad_gpebo_control.simulation`) and the
observer node step the same stage. It runs compiled
(:class:`~quad_gpebo_control.kernels.stages.CompiledObserverStage`: the same
kernel as the offline loop, so a lockstep run through the nodes steps exactly
the offline arithmetic).
"""

from __future__ import annotations

from ..kernels.stages import CompiledObserverStage

__all__ = ["ObserverStage"]

ObserverStage = CompiledObserverStage
"""An observer fed with pose and rotor speeds, one compiled step per call, as the observer node feeds it."""
