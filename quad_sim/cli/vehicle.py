"""``quad-gpebo vehicle``: a vehicle's derived numbers."""

from __future__ import annotations

import argparse

from .config import config_argument, load_config


def add_vehicle_arguments(parser: argparse.ArgumentParser) -> None:
    config_argument(parser)


def vehicle_report(scenario) -> str:
    """What :mod:`.params.vehicles` derives from a scenario's vehicle, beside what the files set."""
    from quad_gpebo_control.model import RigidBody
    from quad_gpebo_control.params import auto_restart_period, disturbance_gains, hover_headroom

    m, a = scenario.plant.model, scenario.plant.actuator
    body = RigidBody.from_params(m)
    w_h = body.hover_speed()
    lines = [f"vehicle: {scenario.source}",
             f"  mass {m.mass:g} kg, inertia {', '.join(f'{v:g}' for v in m.inertia)} kg m^2, arm {m.arm_length:g} m, "
             f"C_T {m.c_t:g}, C_m {m.c_m:g}, k_t {m.k_t:g}, k_c {m.k_c:g}",
             f"  rotors: {a.mode}, [{a.rotor_speed_min:g}, {a.rotor_speed_max:g}] rad/s, topic order "
             f"{list(scenario.plant.rotors.order)}; hover {w_h:.6g} rad/s, thrust/weight "
             f"{4 * m.c_t * a.rotor_speed_max ** 2 / (m.mass * m.gravity):.3g} (at rotor_speed_max)",
             f"  drag A_i: {', '.join(f'{v + 0.0:.4g}' for v in body.drag)} 1/s"]
    force, torque = disturbance_gains(m, a)
    if a.mode == "limited":
        collective, torques = hover_headroom(m, a)
        lines.append(f"  headroom at hover: collective {collective:.4g} m/s^2, roll/pitch/yaw "
                     f"{', '.join(f'{v:.4g}' for v in torques)} rad/s^2")
    d = scenario.plant.disturbance
    lines += [f"  disturbance gains by the rule: force {', '.join(f'{v:.4g}' for v in force)}, torque "
              f"{', '.join(f'{v:.4g}' for v in torque)}; the files give force "
              f"{', '.join(f'{v:.4g}' for v in d.force.gain)}, torque {', '.join(f'{v:.4g}' for v in d.torque.gain)}",
              f"  restart_period auto: {auto_restart_period(m):.4g} s; the files give "
              f"{scenario.observer.gpebo.restart_period:.4g} s",
              f"  command_filter.start: {scenario.controller.command_filter.start}"]
    return "\n".join(lines)


def run_vehicle(args) -> int:
    print(vehicle_report(load_config(args)))
    return 0
