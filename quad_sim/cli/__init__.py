"""``quad-gpebo``: the project's command line.

Every subcommand is a function ``run(args) -> int`` with its own ``--help``;
expected failures (bad parameters, unreadable bags) print one ``error:`` line
and exit 2, never a traceback.

Subcommands are registered in :data:`COMMANDS` as ``name -> (module, help)``; the module defines
``add_NAME_arguments(parser)`` and ``run_NAME(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from quad_gpebo_control.blas import single_threaded_blas
from quad_gpebo_control.errors import QuadGpeboError

COMMANDS: dict[str, tuple[str, str]] = {  # name -> (module, help); the module defines add_NAME_arguments, run_NAME
    "experiment": ("quad_sim.cli.experiment",
                   "run the paper's experiment (three schemes) and print ISE/IAE beside the paper"),
    "bench": ("quad_sim.cli.bench", "time the schemes offline and through the nodes"),
    "vehicle": ("quad_sim.cli.vehicle",
                "a vehicle's derived numbers: hover speed, headroom, the scaled disturbance, restart_period auto"),
    "params": ("quad_sim.cli.params",
               "print every node parameter (name, default, unit, allowed values, meaning) as Markdown"),
    "launch": ("quad_sim.launch.commands", "start plant, observer and controller nodes as separate processes"),
    "evaluate": ("quad_sim.bag.evaluate", "metrics and figures from recorded bags alone"),
    "reestimate": ("quad_sim.bag.evaluate",
                   "run an observer offline over a bag and evaluate it against the bag's truth"),
    "play": ("quad_gpebo_control.bag.commands", "republish a bag's topics with their original timing"),
    "bag": ("quad_gpebo_control.bag.commands", "bag info / repair"),
    "sweep": ("quad_sim.montecarlo.commands", "Monte Carlo robustness study of every scheme"),
    "tune": ("quad_sim.montecarlo.commands", "pick each observer's bandwidth by one rule and compare fairly"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quad-gpebo",
        description="ARGPEBO + CNFTSM quadcopter control: the paper's experiment, ROS 2 nodes, bags, studies.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, help_text) in COMMANDS.items():
        add, run = f"add_{name}_arguments", f"run_{name}"
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name and module.startswith(err.name):
                continue  # a part not written or not installed
            raise
        if not hasattr(mod, add):
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        getattr(mod, add)(p)
        p.set_defaults(_run=getattr(mod, run))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv``, run the subcommand; exit code (2: an ``error:`` line; 130: SIGINT or SIGTERM).

    SIGTERM raises KeyboardInterrupt as Ctrl-C does (:func:`~.launch.supervisor.sigterm_interrupts`), so
    every command stops what it started (nodes, sweep workers) and prints its partial report.
    """
    from ..launch.supervisor import sigterm_interrupts

    args = build_parser().parse_args(argv)
    single_threaded_blas()  # numpy's BLAS threads only spin on the cores our kernels need (blas.py)
    try:
        with sigterm_interrupts():
            return int(args._run(args) or 0)
    except QuadGpeboError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        if str(err):  # the partial report (RunInterrupted: the launcher's summary line)
            print(str(err), file=sys.stderr)
        print("interrupted", file=sys.stderr)
        return 130

