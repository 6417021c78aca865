"""RotorPy's ``Multirotor`` as the simulated vehicle, behind the same interface as :class:`~.plant.Plant`.

``plant.backend: rotorpy`` (an optional extra: ``pip install -e .[rotorpy]``)
steps RotorPy 3.0's multirotor model -- full rigid-body dynamics on the
quaternion, first-order motors (``tau_m``), parasitic and rotor drag,
translational lift, wind -- instead of the paper's model. Everything around it
(the plant node's topics, lockstep and real time, the watchdog, the recorder's
acks, the report, the offline runner) is unchanged: the node only calls
:meth:`RotorpyPlant.step`, :meth:`~RotorpyPlant.pose` and
:meth:`~RotorpyPlant.lumped_disturbance`.

The vehicle (:func:`quad_params`)
    RotorPy's ``quad_params`` from our parameters: ``model.mass``,
    ``model.inertia`` (``Ixx, Iyy, Izz``, no products), ``model.c_t``
    (``k_eta``), ``model.c_m`` (``k_m``), ``actuator.rotor_speed_max``; the
    rotor positions and spin directions are *our* rotors 1..4 (:func:`rotor_layout`,
    read off the mixer), so RotorPy's rotor i is our ``rotor_i`` and no
    reordering is needed; RotorPy's own coefficients (drag, rotor drag,
    inflow, lift, flapping) from ``plant.rotorpy``; the motor time constant ``tau_m`` is
    ``model.motor_time_constant``, the one our own plant and the observers use (> 0 here: RotorPy has no
    instant rotors).
    RotorPy's gravity is set to ``model.gravity``.

The disturbances
    RotorPy's wind (``plant.rotorpy.wind``) acts through its aerodynamics;
    with ``plant.rotorpy.external_disturbance`` the profiles of
    ``plant.disturbance`` are added as accelerations, ``F_d`` to the linear
    and ``tau_d`` to the *body* angular acceleration (our plant adds
    ``tau_d`` to the Euler-angle accelerations; the two agree at level attitude).

Ground truth of the lumped disturbance (:meth:`RotorpyPlant.lumped_disturbance`)
    Whatever RotorPy's model implies beyond the paper's nominal model: the
    true acceleration (RotorPy's derivative at the current state, Euler-angle
    accelerations by :func:`~quad_gpebo_control.frames.euler_accelerations`)
    minus ``A x_2 + b(U, angles)`` of the nominal model at the rotors'
    *actual* (lagged) speeds: ``eta_2 = x_2' - A x_2 - b``. It holds the drag
    the linear ``k_t`` does not capture, the gyroscopic coupling, the wind and
    the external profiles.

State
    The 12-vector of :class:`~.plant.Plant` (position, Z-Y-X Euler angles
    with yaw unwrapped, world velocity, Euler-angle rates), converted from
    RotorPy's state after every step; :attr:`RotorpyPlant.rotor_speeds` are
    the motors' actual speeds.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from quad_gpebo_control.errors import ConfigError, DivergedError
from quad_gpebo_control.frames import (body_rates_to_euler, euler_accelerations, euler_rates_to_body,
                                       euler_to_quaternion, quaternion_to_euler, unwrap)
from quad_gpebo_control.model import RigidBody, mixer

__all__ = ["RotorpyPlant", "quad_params", "rotor_layout", "require_rotorpy", "EXTRA"]

EXTRA = "pip install -e .[rotorpy]  (or: make rotorpy)"


def require_rotorpy():
    """RotorPy's ``Multirotor`` class, or one :class:`ConfigError` line naming the extra to install."""
    try:
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError as err:
        raise ConfigError("plant.backend", f"'rotorpy' needs the optional RotorPy extra ({err}); "
                          f"install it with: {EXTRA}") from None
    return Multirotor


def rotor_layout(body: RigidBody) -> tuple[np.ndarray, np.ndarray]:
    """Our rotors' positions (4, 3) [m, FLU body frame] and yaw-torque directions (4,), read off the mixer.

    Rotor i alone at ``w_i = 1`` gives ``U2 = y_i C_T``, ``U3 = -x_i C_T`` and
    ``U4 = dir_i C_m`` (:func:`~quad_gpebo_control.model.mixer`: thrust along
    body z at ``(x_i, y_i, 0)``, reaction torque ``dir_i C_m w^2`` about z).
    """
    pos, direction = np.zeros((4, 3)), np.zeros(4)
    for i in range(4):
        u = mixer([1.0 if j == i else 0.0 for j in range(4)], body)
        pos[i] = (-u[2] / body.c_t, u[1] / body.c_t, 0.0)
        direction[i] = math.copysign(1.0, u[3])
    return pos, direction


def quad_params(plant) -> dict:
    """RotorPy's ``quad_params`` dictionary for plant parameters ``plant`` (:class:`PlantParams`).

    Raises :class:`ConfigError` naming the parameter for a vehicle RotorPy
    cannot represent (reversible rotors).
    """
    if plant.actuator.mode != "limited":
        raise ConfigError("actuator.mode", f"got {plant.actuator.mode!r}: RotorPy's rotors cannot reverse; "
                          "allowed with plant.backend 'rotorpy': 'limited'")
    if plant.model.motor_time_constant <= 0.0:
        raise ConfigError("model.motor_time_constant", f"got {plant.model.motor_time_constant!r} s: RotorPy's "
                          "motors divide by tau_m (no instant rotors); allowed with plant.backend 'rotorpy': > 0")
    m, r = plant.model, plant.rotorpy
    pos, direction = rotor_layout(RigidBody.from_params(m))
    ix, iy, iz = m.inertia
    return {
        "mass": m.mass, "Ixx": ix, "Iyy": iy, "Izz": iz, "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0,
        "num_rotors": 4, "rotor_pos": {f"r{i + 1}": pos[i] for i in range(4)},
        "rotor_directions": direction, "rI": np.zeros(3),
        "c_Dx": r.c_d[0], "c_Dy": r.c_d[1], "c_Dz": r.c_d[2],
        "k_eta": m.c_t, "k_m": m.c_m, "k_d": r.k_d, "k_z": r.k_z, "k_h": r.k_h, "k_flap": r.k_flap,
        "tau_m": m.motor_time_constant, "rotor_speed_min": plant.actuator.rotor_speed_min,
        "rotor_speed_max": plant.actuator.rotor_speed_max,
        "motor_noise_std": 0.0,
    }


def _wind(r):
    """RotorPy's wind profile object for ``plant.rotorpy`` (``update(t, position) -> (3,)`` m/s)."""
    from rotorpy.wind.default_winds import ConstantWind, NoWind, SinusoidWind

    if r.wind == "constant":
        return ConstantWind(*r.wind_velocity)
    if r.wind == "sinusoid":
        sine = SinusoidWind(amplitudes=np.array(r.wind_amplitude, dtype=float),
                            frequencies=np.array(r.wind_frequency, dtype=float), phase=np.zeros(3))
        mean = np.array(r.wind_velocity, dtype=float)

        class _Offset:
            def update(self, t, position):
                return mean + sine.update(t, position)

        return _Offset()
    return NoWind()


def _vehicle_class():
    """RotorPy's ``Multirotor`` with an external acceleration added to its derivative (``external``)."""
    multirotor = require_rotorpy()

    class DisturbedMultirotor(multirotor):
        """``external(t) -> (6,)``: F_d added to ``v'`` (world), tau_d to ``w'`` (body); ``t0``: step start."""

        external = None
        t0 = 0.0

        def _s_dot_fn(self, t, s, cmd_rotor_speeds):
            s_dot = super()._s_dot_fn(t, s, cmd_rotor_speeds)
            if self.external is not None:
                d = self.external(self.t0 + t)
                s_dot[3:6] += d[0:3]
                s_dot[10:13] += d[3:6]
            return s_dot

    return DisturbedMultirotor


class RotorpyPlant:
    """One RotorPy vehicle stepped one control period per :meth:`step` (module docstring).

    Parameters
    ----------
    plant : PlantParams
        ``model``, ``actuator``, ``rotorpy``, ``initial_state``, ``control_rate``.
    disturbance : ExternalDisturbance
        F_d, tau_d as functions of time (used when ``rotorpy.external_disturbance``).
    """

    def __init__(self, plant, disturbance):
        self.params = plant
        self.body = RigidBody.from_params(plant.model)  # the nominal model: hover speed, the ground truth's b
        self.vehicle = _vehicle_class()(quad_params(plant), aero=plant.rotorpy.aero)
        self.vehicle.g = plant.model.gravity
        self.vehicle.weight = np.array([0.0, 0.0, -plant.model.mass * plant.model.gravity])
        self.disturbance = disturbance
        self.vehicle.external = self._external if plant.rotorpy.external_disturbance else None
        self.wind = _wind(plant.rotorpy)
        self.period = 1.0 / plant.control_rate
        self.rk4 = plant.rotorpy.integrator == "rk4"
        x0 = [float(v) for v in plant.initial_state]
        hover = min(float(self.body.hover_speed()), plant.actuator.rotor_speed_max)
        self._rp = {"x": np.array(x0[0:3]), "v": np.array(x0[6:9]),
                    "q": np.array(euler_to_quaternion(*x0[3:6])),
                    "w": np.array(euler_rates_to_body(x0[3:6], x0[9:12])),
                    "wind": np.zeros(3), "rotor_speeds": np.full(4, hover)}
        self.k = 0
        self.t = 0.0
        self._sdot, self._sdot_k = None, -1  # RotorPy's derivative at step _sdot_k (lumped_disturbance)
        self._psi = x0[5]
        self.state = x0
        self._rp["wind"] = np.asarray(self.wind.update(0.0, self._rp["x"]), dtype=float)

    def _external(self, t: float) -> np.ndarray:
        """The disturbance profiles at ``t`` (6), what RotorPy's derivative adds (``plant.disturbance`` may be
        replaced while the node runs)."""
        return np.asarray(self.disturbance(t), dtype=float)

    @property
    def rotor_speeds(self) -> list[float]:
        """The motors' actual speeds [rad/s], our rotor order."""
        return self._rp["rotor_speeds"].tolist()

    def pose(self) -> list[float]:
        """The measurement: position and Euler angles (6). No velocity."""
        return self.state[:6]

    def warm(self) -> None:
        """One step on a copy (this plant is untouched): RotorPy's and scipy's first-call costs at start-up, not in
        the first real-time tick (as :meth:`quad_sim.plant.Plant.warm`)."""
        copy.deepcopy(self).step(self.rotor_speeds)

    def step(self, omega) -> list[float]:
        """Hold rotor speed commands ``omega`` (4, our order) for one period; return the new state."""
        cmd = np.asarray(omega, dtype=float)
        self.vehicle.t0 = self.t
        try:
            self._rp = self._rk4(cmd) if self.rk4 else self.vehicle.step(self._rp, {"cmd_motor_speeds": cmd},
                                                                          self.period)
        except (ValueError, FloatingPointError) as err:
            raise DivergedError(f"the simulated vehicle diverged at t = {self.t:g} s: {err}") from None
        self.k += 1
        self.t = self.k * self.period
        self._rp["wind"] = np.asarray(self.wind.update(self.t, self._rp["x"]), dtype=float)
        state = self._state()
        if not math.isfinite(sum(state)):
            raise DivergedError(f"the simulated vehicle diverged at t = {self.t:g} s: its state left the float range")
        self.state = state
        return state

    def _rk4(self, cmd: np.ndarray) -> dict:
        """One classical RK4 step of RotorPy's derivative (``integrator: rk4``), quaternion renormalised."""
        mr, h = self.vehicle, self.period
        cmd = np.clip(cmd, mr.rotor_speed_min, mr.rotor_speed_max)
        s = mr._pack_state(self._rp)
        if self._sdot_k == self.k:  # the derivative lumped_disturbance() took at this state: the same k1, but
            k1 = self._sdot.copy()  # for the motors' response to this command (RotorPy's rotor_accel line)
            k1[16:] = (1 / mr.tau_m) * (cmd - s[16:])
        else:
            k1 = mr._s_dot_fn(0.0, s, cmd)
        k2 = mr._s_dot_fn(0.5 * h, s + 0.5 * h * k1, cmd)
        k3 = mr._s_dot_fn(0.5 * h, s + 0.5 * h * k2, cmd)
        k4 = mr._s_dot_fn(h, s + h * k3, cmd)
        out = mr._unpack_state(s + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4))
        out["q"] = out["q"] / np.linalg.norm(out["q"])
        return out

    def _state(self) -> list[float]:
        rp = self._rp
        phi, theta, psi = quaternion_to_euler(*rp["q"].tolist())
        self._psi = psi = unwrap(psi, self._psi)
        angles = (phi, theta, psi)
        return [*rp["x"].tolist(), *angles, *rp["v"].tolist(), *body_rates_to_euler(angles, rp["w"].tolist())]

    def lumped_disturbance(self) -> list[float]:
        """True eta_2 (6) at the current state: RotorPy's acceleration minus the nominal ``A x_2 + b`` (module
        docstring), at the motors' actual speeds."""
        mr, rp, x = self.vehicle, self._rp, self.state
        mr.t0 = self.t
        s_dot = mr._s_dot_fn(0.0, mr._pack_state(rp), rp["rotor_speeds"])
        self._sdot, self._sdot_k = s_dot, self.k  # the next RK4 step's k1 (but for the motors' term)
        accel = [*s_dot[3:6].tolist(), *euler_accelerations(x[3:6], rp["w"].tolist(), s_dot[10:13].tolist())]
        b = self.body.channel_inputs(mixer(self.rotor_speeds, self.body), x[3:6])
        a = self.body.drag
        return [accel[i] - a[i] * x[6 + i] - b[i] for i in range(6)]
