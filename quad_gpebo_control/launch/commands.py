"""``quad-gpebo launch``: the command line of :func:`~.supervisor.launch`.

    quad-gpebo launch [config.yaml] --scheme gpebo [--timing realtime]
    python -m quad_gpebo_control.launch [config.yaml] --scheme gpebo [--timing realtime]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ConfigError
from ..params import EXECUTORS, OBSERVER_KINDS, STORAGES, TIMINGS
from .overrides import parse_set
from .supervisor import launch, sigterm_interrupts

__all__ = ["add_launch_arguments", "run_launch", "main_launch"]

_DESCRIPTION = "Start the plant, observer and controller as three processes (no ``ros2 launch`` needed)."


def add_launch_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``quad-gpebo launch`` arguments."""
    parser.add_argument("config", nargs="?", default=None,
                        help="scenario params file (default: the packaged paper.yaml)")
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
    from ..params import default_config_path

    return default_config_path()


def run_launch(args: argparse.Namespace) -> int:
    """Run :func:`launch` from parsed :func:`add_launch_arguments` arguments; returns the exit code."""
    try:
        config = args.config or _default_config()
        record = {"output_dir": args.output_dir, "storage": args.storage} if args.record else None
        node_params = {"all": {"executor": args.executor}} if args.executor else None
        with sigterm_interrupts():  # SIGTERM (timeout, systemd, CI) stops the nodes as Ctrl-C does
            result = launch(config, args.scheme, domain_id=args.domain_id, timing=args.timing, record=record,
                            extra_params=parse_set(args.set), node_params=node_params,
                            log_prefix=not args.no_prefix, duration=args.duration, fused=args.fused)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return result.returncode


def main_launch(argv: list[str] | None = None) -> int:
    """``python -m quad_gpebo_control.launch``: parse ``argv`` and run."""
    parser = add_launch_arguments(argparse.ArgumentParser(prog="quad-gpebo launch", description=_DESCRIPTION))
    return run_launch(parser.parse_args(argv))

