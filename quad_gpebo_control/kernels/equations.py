"""The core's equations, compiled: numba compiles the very functions the readable classes call.

Each equation of the core is one plain function in the module that derives it
(STYLE 13), written with operators and the
:mod:`~quad_gpebo_control.numerics` primitives only. Python runs it on floats
or (B,) arrays (the primitives dispatch on the type); this module makes the
same functions callable from the kernels and the continuous loop:

* every primitive of :data:`numerics.FLOAT_PATHS <quad_gpebo_control.numerics.FLOAT_PATHS>` compiles as its
  float path (``numba.extending.overload``);
* every function of :data:`SHARED` compiles as written (``register_jitable``),
  with the kernels' options (``error_model="numpy"``: IEEE inf/NaN, no exception; no fastmath).

A kernel calls them by their own names (``channel_law(...)``); numba links the
compiled equation into the kernel's machine code, so the kernel's cache entry
depends on the core files: :mod:`quad_gpebo_control.kernels.numba_cache` keys it by
every file the kernel imports, and an edit of an equation recompiles its callers.
Import this module before any kernel that calls them is compiled.
"""

from __future__ import annotations

import types as pytypes

from numba.extending import overload, register_jitable

from .. import frames, model, numerics
from ..control import allocation, cnftsm, command_filter, smoothing
from ..observers import gpebo, restarting

__all__ = ["JIT_OPTIONS", "SHARED"]

JIT_OPTIONS = {"error_model": "numpy"}

SHARED = (
    numerics.sat,
    frames.attitude_trig, frames.euler_to_quaternion, frames.quaternion_to_euler, frames.normalised,
    frames.quaternion_round_trip,
    frames.nearest_turn, frames.thrust_axis, frames.world_to_body, frames.body_to_world, frames._rates_to_body,
    frames._rates_to_euler,
    model.drag_coefficients, model.coupling_coefficients, model.rotor_mix, model.channel_inputs,
    model.lumped_disturbance, model.accelerations, model.motor_decay, model.motor_rate, model.motor_step,
    model.hover_speed,
    allocation.squared_speed_demands, allocation._lower, allocation._clamp, allocation._yaw_kept,
    allocation.desaturated_squares, allocation.rotor_speeds,
    smoothing.shaping_power, cnftsm.channel_law, cnftsm.desired_attitude, command_filter.filter_step,
    command_filter.filter_acceleration,
    gpebo.adaptation_step, gpebo.adaptation_rate, gpebo.drem_step, gpebo.lre_update, restarting.smootherstep,
)
"""The equations the kernels and the continuous loop compile (each defined once, in its core module)."""


def _float_path(impl):
    """numba's implementation of a primitive: ``impl`` itself, or a plain function calling a builtin."""
    if isinstance(impl, pytypes.FunctionType):
        return impl
    builtin = impl
    return lambda *args: builtin(*args)


def _register() -> None:
    for primitive, impl in (*numerics.FLOAT_PATHS.items(), *smoothing.FLOAT_PATHS.items()):
        compiled = _float_path(impl)
        overload(primitive, jit_options=JIT_OPTIONS, strict=False)(lambda *args, _f=compiled: _f)
    for function in SHARED:
        register_jitable(**JIT_OPTIONS)(function)


_register()
