"""Replay timing of a bag, ROS-free: ``play(bag, publish, ...)`` calls ``publish`` on schedule.

The ROS side (publishers, ``/clock``) is :mod:`quad_gpebo_control.bag.player_node`;
this module only decides *when* each recorded message goes out, so it can be
tested without DDS.

Timing: message ``i`` with bag stamp ``t_i`` is published at wall (monotonic)
time ``w0 + (t_i - t0) / rate``, where ``t0`` is the bag start plus
``start_offset`` and ``w0`` the moment playback started. A player that falls
behind publishes immediately (never skips).

What the player guarantees (and the tests check): it publishes every selected
message once per pass, in bag-time order (stamp order; messages with equal
stamps in the order the bag stores them), never before its due time, and its
lateness is measured (``max_late_s``). A subscriber receives each topic in
order (one reliable writer per topic); the interleaving of *different* topics
at a subscriber is not guaranteed -- each topic has its own DDS writer and
reader, and the receiving executor picks which ready subscription to serve
first -- so consumers that pair topics do it by stamp, as the nodes do. The bag's timeline is whatever the
recorder stamped (sim time of the header stamps by default, see
``recorder_node``), so replay follows sim time at ``rate`` x real time.

``/clock``: with ``clock=`` a callable, it is called with the bag time (ns)
before every message whose stamp advanced the timeline, and at least every
``clock_period`` s of bag time while waiting, and the recorded ``/clock``
topic is not replayed (it would be a second, conflicting clock).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import BagError
from .reader import Bag, open_bag

__all__ = ["CLOCK_TOPIC", "PlayStats", "play"]

CLOCK_TOPIC = "/clock"


@dataclass
class PlayStats:
    published: Counter = field(default_factory=Counter)  # topic -> count (all loops)
    loops: int = 0  # completed passes over the bag
    max_late_s: float = 0.0  # worst lateness of a publish w.r.t. its schedule
    wall_s: float = 0.0
    stopped: bool = False  # ended by should_stop()
    started: float = float("nan")  # monotonic time w0 of the first pass: message i is due at w0 + (t_i - t0) / rate

    @property
    def total(self) -> int:
        return sum(self.published.values())


def play(
    bag: Bag | Path | str,
    publish: Callable[[str, bytes, int], None],
    *,
    rate: float = 1.0,
    start_offset: float = 0.0,
    topics: Iterable[str] | None = None,
    loop: bool = False,
    clock: Callable[[int], None] | None = None,
    clock_period: float = 0.01,
    should_stop: Callable[[], bool] = lambda: False,
    monotonic: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
) -> PlayStats:
    """Publish a bag's messages with their recorded timing.

    Parameters
    ----------
    bag : Bag, Path or str
        An open :class:`Bag` or a bag directory.
    publish : callable
        ``publish(topic, cdr_bytes, t_ns)``.
    rate : float
        Speed factor (2.0 = twice as fast); must be > 0.
    start_offset : float
        Seconds of bag time to skip from the start.
    topics : iterable of str, optional
        Only these topics (default all; ``/clock`` excluded if ``clock``).
    loop : bool
        Start over at the end until ``should_stop()``.
    clock : callable, optional
        ``clock(t_ns)`` publishes the bag time as ``/clock``.
    clock_period : float
        Bag-time seconds between clock ticks while waiting.
    should_stop : callable
        Polled at least every 50 ms of waiting and between messages.
    monotonic, sleep : callable
        The clock and the sleep (replaceable in tests).

    Returns
    -------
    PlayStats
        Messages published per topic, loops, worst lateness, wall time.
    """
    if not rate > 0:
        raise BagError(f"rate must be > 0, got {rate!r}")
    if start_offset < 0:
        raise BagError(f"start_offset must be >= 0, got {start_offset!r}")
    own = not isinstance(bag, Bag)
    b = open_bag(bag) if own else bag
    try:
        return _play(b, publish, rate, start_offset, topics, loop, clock, clock_period,
                     should_stop, monotonic, sleep)
    finally:
        if own:
            b.close()


def _play(bag, publish, rate, start_offset, topics, loop, clock, clock_period, should_stop,
          monotonic, sleep) -> PlayStats:
    info = bag.info()
    selected = list(info.topics) if topics is None else list(topics)
    if clock is not None:
        selected = [t for t in selected if t != CLOCK_TOPIC]
    unknown = [t for t in selected if t not in info.topics]
    if unknown:
        raise BagError(f"{bag.path}: no topic(s) {', '.join(unknown)} in the bag")
    stats = PlayStats()
    if not selected or info.message_count == 0:
        return stats
    t0 = info.start_ns + round(start_offset * 1e9)
    period_ns = max(1, int(clock_period * 1e9))
    wall_start = monotonic()

    while True:
        w0 = monotonic()
        if stats.loops == 0:
            stats.started = w0
        last_clock = None
        for m in bag.messages(selected, start_ns=t0, raw=True):
            due = w0 + (m.t_ns - t0) / 1e9 / rate
            while True:
                if should_stop():
                    stats.stopped = True
                    stats.wall_s = monotonic() - wall_start
                    return stats
                now = monotonic()
                remaining = due - now
                if remaining <= 0:
                    break
                if clock is not None:
                    # keep /clock ticking through gaps
                    bag_now = t0 + int((now - w0) * rate * 1e9)
                    due_tick = last_clock is None or bag_now - last_clock >= period_ns
                    if due_tick and bag_now < m.t_ns:
                        clock(bag_now)
                        last_clock = bag_now
                    step = min(remaining, 0.05, clock_period / rate)
                else:
                    step = min(remaining, 0.05)
                sleep(step)
            stats.max_late_s = max(stats.max_late_s, -remaining)
            if clock is not None and (last_clock is None or m.t_ns > last_clock):
                clock(m.t_ns)
                last_clock = m.t_ns
            publish(m.topic, m.msg, m.t_ns)
            stats.published[m.topic] += 1
        stats.loops += 1
        if not loop or should_stop():
            stats.stopped = should_stop()
            break
    stats.wall_s = monotonic() - wall_start
    return stats
