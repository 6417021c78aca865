"""The end-of-launch summary: every node's report on one line, and what the recorder missed."""

from __future__ import annotations

import math
from typing import Iterable

__all__ = ["missed_messages", "summary_line"]


def missed_messages(reports: dict[str, dict], nodes: Iterable[str]) -> dict[str, int]:
    """Per recorded topic: published by the loop nodes minus written by the recorder (diagnostics excluded:
    each node publishes a last one as it stops)."""
    nodes = tuple(nodes)
    rec = reports.get("recorder")
    if rec is None or any(n not in reports for n in nodes):
        return {}
    published: dict[str, int] = {}
    for node in nodes:
        for topic, n in reports[node].get("published", {}).items():
            published[topic] = published.get(topic, 0) + n
    return {topic: max(0, published.get(topic, 0) - n) for topic, n in sorted(rec.get("counts", {}).items())
            if not topic.endswith("/diagnostics")}


def summary_line(reports: dict[str, dict], missed: dict[str, int], failed: str | None) -> str:
    """One line with every node's report (:mod:`.supervisor`)."""
    parts = []
    plant = reports.get("plant")
    if plant is not None:
        c = plant.get("counts", {})
        head = (f"plant {plant.get('steps')} steps in {plant.get('wall_s', math.nan):.2f} s wall "
                f"({plant.get('cycles_per_s', math.nan):.0f} cycles/s)")
        if plant.get("stopped_by"):
            head += f", stopped by {plant['stopped_by']}"
        parts.append(head + f"; watchdog ticks {c.get('watchdog_ticks', 0)}, missed deadlines "
                     f"{c.get('missed_deadlines', 0)}, late {c.get('late', 0)}, missing {c.get('missing', 0)}, "
                     f"rejected {c.get('rejected', 0)}, republished {c.get('republished', 0)}")
    else:
        parts.append("plant: no report")
    obs = reports.get("observer")
    if obs is not None:
        c = obs.get("counts", {})
        parts.append(f"observer {c.get('estimates', 0)} estimates, rejected {c.get('rejected', 0)}, "
                     f"held commands {c.get('held_commands', 0)}")
    ctl = reports.get("controller")
    if ctl is not None:
        c = ctl.get("counts", {})
        parts.append(f"controller {c.get('commands', 0)} commands, rejected {c.get('rejected', 0)}, "
                     f"fallback steps {c.get('fallback_steps', 0)}, stale steps {c.get('stale_steps', 0)}")
    rec = reports.get("recorder")
    if rec is not None:
        if not missed:
            lost = "? (a node's report is missing)"
        else:
            lost = str(sum(missed.values()))
            detail = ", ".join(f"{t} {n}" for t, n in missed.items() if n)
            lost += f" ({detail})" if detail else ""
        parts.append(f"recorder {rec.get('messages', 0)} messages, missed {lost}")
    return "summary: " + "; ".join(parts) + (f" [{failed}]" if failed else "")

