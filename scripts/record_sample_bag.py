"""Re-record the committed sample bag ``bags/sample-gpebo``: the first 12 s of the paper's ARGPEBO run,
recorded through the three nodes in lockstep (the recorder acknowledges every step), zstd-compressed MCAP.

    .venv/bin/python scripts/record_sample_bag.py [--domain-id N]

Run it whenever the loop's numbers change (test/bag/test_sample_bag.py replays the bag into a fresh observer
node and expects every recorded estimate back to 1e-12).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from quad_sim.launch import launch

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "bags" / "sample-gpebo"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: the environment's)")
    parser.add_argument("--duration", type=float, default=12.0, help="simulated seconds (default 12)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / SAMPLE.name
        result = launch(ROOT / "config" / "paper.yaml", "gpebo", domain_id=args.domain_id, duration=args.duration,
                        record={"bag_path": str(bag), "compress": True}, quiet=True, timeout=600)
        if result.returncode != 0:
            print("\n".join(result.output[-20:]), file=sys.stderr)
            return result.returncode
        print(result.summary)
        shutil.rmtree(SAMPLE, ignore_errors=True)
        shutil.copytree(bag, SAMPLE)
    print(f"wrote {SAMPLE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
