"""``python -m quad_sim.cli``: as ``quad-gpebo``."""

import sys

from . import main

sys.exit(main())
