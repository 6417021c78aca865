"""The end-of-launch summary: every node's report on one line, and what the recorder missed."""

from __future__ import annotations

import math
from typing import Iterable

__all__ = ["missed_messages", "recorder_verdict", "summary_line"]


def missed_messages(reports: dict[str, dict], nodes: Iterable[str]) -> dict[str, int] | None:
    """Per recorded topic that lost any: published by the loop nodes minus written by the recorder (diagnostics
    excluded: each node publishes a last one as it stops). ``{}``: the recorder missed nothing; None: not
    known (no recorder, or a node's report is missing)."""
    nodes = tuple(nodes)
    rec = reports.get("recorder")
    if rec is None or any(n not in reports for n in nodes):
        return None
    published: dict[str, int] = {}
    for node in nodes:
        for topic, n in reports[node].get("published", {}).items():
            published[topic] = published.get(topic, 0) + n
    lost = {topic: published.get(topic, 0) - n for topic, n in sorted(rec.get("counts", {}).items())
            if not topic.endswith("/diagnostics")}
    return {topic: n for topic, n in lost.items() if n > 0}


def recorder_verdict(missed: dict[str, int] | None, lossless: bool) -> str | None:
    """The launcher's line about a finished recorded run whose recorder did not write everything, or None.

    ``lossless`` (lockstep, the recorder gating the plant): any loss, or a report missing, is a defect:
    an ``error:`` line (the launch then fails). Otherwise (real time) a ``warning:`` line: the loss is reported.
    """
    if missed == {}:
        return None
    what = ("its report or a node's is missing" if missed is None else
            f"it missed {sum(missed.values())} ({', '.join(f'{t} {n}' for t, n in missed.items())})")
    if lossless:
        return f"error: the recorder did not write every message of the lockstep run: {what}"
    return f"warning: the recorder did not write every message of the run: {what}"


def summary_line(reports: dict[str, dict], missed: dict[str, int] | None, failed: str | None) -> str:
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
        if missed is None:
            lost = "? (a node's report is missing)"
        else:
            lost = str(sum(missed.values()))
            detail = ", ".join(f"{t} {n}" for t, n in missed.items())
            lost += f" ({detail})" if detail else ""
        parts.append(f"recorder {rec.get('messages', 0)} messages, missed {lost}")
    return "summary: " + "; ".join(parts) + (f" [{failed}]" if failed else "")

