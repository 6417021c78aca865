"""The 3-scheme table of docs/vehicles.md from ``quad-gpebo experiment --vehicle V --json r_V.json`` files.

    for V in hummingbird crazyflie x500; do
        quad-gpebo experiment --vehicle $V --duration 120 --no-figures --json /tmp/r_$V.json
    done
    python scripts/vehicle_table.py /tmp/r_hummingbird.json /tmp/r_crazyflie.json /tmp/r_x500.json

One Markdown row per vehicle and scheme: position RMSE after 5 s per axis [m], the commanded rotor speed
range [rad/s], the share of steps whose four commanded speeds are within the limits, the share of steps
after 1 s whose demand is beyond the limits (saturated), and when the run diverged.
"""

from __future__ import annotations

import json
import sys

LABELS = {"nftsm": "NFTSM", "eso": "CNFTSM+ESO", "gpebo": "CNFTSM+ARGPEBO"}


def rows(path: str) -> list[str]:
    doc = json.load(open(path))
    vehicle = doc.get("vehicle") or doc.get("config", path)
    out = []
    for scheme in ("nftsm", "eso", "gpebo"):
        m = doc["schemes"].get(scheme)
        if m is None:
            continue
        rmse = " / ".join(f"{m['RMSE'][a]:.3f}" for a in "xyz")
        lo, hi = m["rotor_speed_range"]
        diverged = "no" if m["diverged_at"] is None else f"at {m['diverged_at']:.2f} s"
        out.append(f"| {vehicle} | {LABELS[scheme]} | {rmse} | {lo:.0f} .. {hi:.0f} | "
                   f"{100 * m['within_limits_fraction']:.4g} % | {100 * m['saturated_fraction']:.3f} % | {diverged} |")
    return out


def main(paths: list[str]) -> int:
    print("| vehicle | scheme | RMSE after 5 s x / y / z [m] | rotor speeds [rad/s] | within limits | "
          "saturated after 1 s | diverged |")
    print("|---|---|---|---|---|---|---|")
    for path in paths:
        print("\n".join(rows(path)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
