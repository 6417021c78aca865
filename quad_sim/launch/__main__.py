"""``python -m quad_sim.launch``: as ``quad-gpebo launch``."""

from __future__ import annotations

import sys

from .commands import main_launch

if __name__ == "__main__":
    sys.exit(main_launch())
