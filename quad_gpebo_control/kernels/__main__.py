"""``python -m quad_gpebo_control.kernels --warm``: compile every kernel into numba's cache."""

from __future__ import annotations

import argparse
import sys


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quad_gpebo_control.kernels", description=__doc__)
    parser.add_argument("--warm", action="store_true", help="compile (or load) every kernel now")
    args = parser.parse_args(argv)
    if args.warm:
        from .program import warm

        warm()
    return 0


if __name__ == "__main__":
    sys.exit(main())
