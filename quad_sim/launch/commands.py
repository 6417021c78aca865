"""``quad-gpebo launch``: the command line of :func:`~.supervisor.launch`.

    quad-gpebo launch [config.yaml ...] [--vehicle NAME] --scheme gpebo [--timing realtime]
    python -m quad_sim.launch [config.yaml] --scheme gpebo [--timing realtime]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import EXECUTORS, OBSERVER_KINDS, STORAGES, TIMINGS
from .overrides import parse_set
from .supervisor import launch, sigterm_interrupts

__all__ = ["add_launch_arguments", "run_launch", "main_launch"]

_DESCRIPTION = "Start the plant, observer and controller as three processes (no ``ros2 launch`` needed)."


def add_launch_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``quad-gpebo launch`` arguments."""
    parser.add_argument("config", nargs="*", default=None,
                        help="scenario params file(s), layered: a later file wins (default: the packaged paper.yaml)")
    parser.add_argument("--vehicle", default=None, metavar="NAME",
                        help="a shipped vehicle, config/vehicles/NAME.yaml, layered over the config (docs/vehicles.md)")
    parser.add_argument("--scheme", choices=(*OBSERVER_KINDS, "nftsm"), default="gpebo",
                        help="observer kind (nftsm = none)")
    parser.add_argument("--timing", choices=TIMINGS, default="lockstep")
    parser.add_argument("--duration", type=float, default=None, help="run length [s] (default: the config's)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: the environment's; unset: a domain leased for this run alone)")
    parser.add_argument("--no-record", dest="record", action="store_false",
                        help="do not record (by default every run is recorded to OUTPUT_DIR/<scheme>-<UTC time>)")
    parser.add_argument("--output-dir", default="bags", help="bag directory (default: bags)")
    parser.add_argument("--storage", choices=STORAGES, default="mcap", help="bag storage (default: mcap)")
    parser.add_argument("--set", action="append", default=[], metavar="NODE:NAME=VALUE",
                        help="override a parameter, e.g. plant:duration=10 or all:control_rate=500 (YAML value)")
    parser.add_argument("--executor", choices=EXECUTORS, default=None, help="rclpy executor of the nodes")
    parser.add_argument("--fused", action="store_true",
                        help="observer and controller in one process (estimator_controller_node): one callback "
                             "per pose, the same messages")
    parser.add_argument("--no-prefix", action="store_true", help="do not prefix output lines with [node]")
    return parser


def _default_config() -> Path:
    from quad_gpebo_control.params import default_config_path

    return default_config_path()


def run_launch(args: argparse.Namespace) -> int:
    """Run :func:`launch` from parsed :func:`add_launch_arguments` arguments; returns the exit code."""
    import tempfile

    tmp = tempfile.TemporaryDirectory(prefix="quad_gpebo_config_")
    try:
        config = _one_config(args, Path(tmp.name))
        record = {"output_dir": args.output_dir, "storage": args.storage} if args.record else None
        node_params = {"all": {"executor": args.executor}} if args.executor else None
        with sigterm_interrupts():  # SIGTERM (timeout, systemd, CI) stops the nodes as Ctrl-C does
            result = launch(config, args.scheme, domain_id=args.domain_id, timing=args.timing, record=record,
                            extra_params=parse_set(args.set), node_params=node_params,
                            log_prefix=not args.no_prefix, duration=args.duration, fused=args.fused)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    finally:
        tmp.cleanup()
    return result.returncode


def _one_config(args: argparse.Namespace, directory: Path) -> Path:
    """The config files and ``--vehicle``'s, validated, as one params file (:func:`~..params.one_params_file`)."""
    from quad_gpebo_control.params import load_scenario, one_params_file, vehicle_path

    files = [Path(c) for c in (args.config or [_default_config()])]
    if getattr(args, "vehicle", None):
        files.append(vehicle_path(args.vehicle))
    load_scenario(files)  # every file and the layered result validated before any process starts
    return one_params_file(files, directory)


def main_launch(argv: list[str] | None = None) -> int:
    """``python -m quad_sim.launch``: parse ``argv`` and run."""
    parser = add_launch_arguments(argparse.ArgumentParser(prog="quad-gpebo launch", description=_DESCRIPTION))
    return run_launch(parser.parse_args(argv))

