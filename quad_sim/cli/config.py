"""The options every scenario command shares: ``--config`` and ``--vehicle``, and the scenario they give."""

from __future__ import annotations

import argparse
from pathlib import Path


def config_argument(parser: argparse.ArgumentParser) -> None:
    from quad_gpebo_control.params import default_config_path

    parser.add_argument("--config", type=Path, nargs="+", default=None, metavar="FILE",
                        help="ROS 2 params file(s), layered: a later file wins (default: the paper scenario, "
                             f"{default_config_path()})")
    parser.add_argument("--vehicle", default=None, metavar="NAME",
                        help="fly a shipped vehicle: config/vehicles/NAME.yaml layered over --config (its helix, "
                             "disturbance scaled to its authority, limited rotors; docs/vehicles.md)")


def config_files(args) -> list[Path]:
    """The params files of ``--config`` and ``--vehicle``, first to last (an unknown vehicle: ConfigError)."""
    from quad_gpebo_control.params import default_config_path, vehicle_path

    files = list(args.config or [default_config_path()])
    if getattr(args, "vehicle", None):
        files.append(vehicle_path(args.vehicle))
    return files


def load_config(args):
    from quad_gpebo_control.params import load_scenario

    return load_scenario(config_files(args))
