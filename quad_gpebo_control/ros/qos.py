"""The QoS profiles of the project's topics (one place; the README's topic contract quotes them).

==========================  =====================================  ==============================
topic                       profile                                why
==========================  =====================================  ==============================
pose, rotor_speeds,         reliable, keep_last 10, volatile       a lost sample would stall the
                            (publishers: keep_last 1000, so a
                            recorder that falls behind does not
                            lose samples)
estimate/odometry,                                                 lockstep loop; depth 10 absorbs
estimate/disturbance,                                              short bursts (in real time a
reference, ground_truth/*                                          longer stall drops the oldest)
``/clock``                  reliable, keep_last 1, volatile        ROS convention is depth 1;
                                                                   reliable matches rclpy's
                                                                   best-effort TimeSource and
                                                                   reliable recorders alike;
                                                                   100 Hz by default (plant
                                                                   ``clock_rate``)
diagnostics                 reliable, keep_last 10, volatile       ROS default
reference (plant, only      reliable, keep_last 100, volatile      evaluation only: never lose one
with ``trace_path``)
==========================  =====================================  ==============================

The loop topics are subscribed with ``raw=True`` and published as bytes
(:mod:`.cdr`): same wire format, a fraction of the Python cost.
"""

from __future__ import annotations

__all__ = ["loop_qos", "publisher_qos", "clock_qos", "PUBLISHER_DEPTH"]

PUBLISHER_DEPTH = 1000


def publisher_qos():
    """The loop topics' publishers: as :func:`loop_qos`, but a history of 1000 samples (1 s at 1 kHz).

    A reliable writer drops a sample for a reader that has not acknowledged it
    once ``depth`` newer samples exist; the loop's own readers keep up, but a
    recorder on a busy machine may fall behind by more than 10 for a moment.
    """
    return loop_qos(PUBLISHER_DEPTH)


def loop_qos(depth: int = 10):
    """Reliable, keep-last ``depth``, volatile: the loop topics (see the module table)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def clock_qos():
    """``/clock``: keep-last 1 (ROS convention), reliable (matches best-effort and reliable readers)."""
    return loop_qos(1)
