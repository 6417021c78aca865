"""Metrics of the three schemes from the compiled core alone (no node conversions), as JSON.

The pure-Python loop the kernels replaced had no node conversions; compare
its ``experiment --json`` schemes with this file's output::

    python scripts/core_metrics.py /tmp/core.json
    python scripts/compare_json.py OLD.json /tmp/core.json   # (compare the "schemes" parts)

Usage: python scripts/core_metrics.py OUT.json [DURATION]
"""

import json
import sys

from quad_sim.offline.experiment import metrics_of, scenario_for
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.simulation import simulate


def main() -> int:
    scenario = load_scenario(default_config_path())
    duration = float(sys.argv[2]) if len(sys.argv) > 2 else None
    out = {s: metrics_of(simulate(scenario_for(scenario, s), duration, roundtrip=False))
           for s in ("nftsm", "eso", "gpebo")}
    with open(sys.argv[1], "w") as f:
        json.dump({"schemes": out}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
