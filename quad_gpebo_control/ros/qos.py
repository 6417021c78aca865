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

**The nodes' subscriptions to loop inputs** (:func:`input_qos`): as above in lockstep; in real time
(``timing: realtime``) best effort with the same depth, ROS's sensor-data convention. A best-effort
reader matches a reliable writer and a best-effort one alike (a motion-capture bridge or a vehicle's
driver that publishes the pose with ``qos_profile_sensor_data``), and the writer then keeps no
acknowledgement traffic with it: a bare 3-process ring of raw pose bytes spent 107-115 us of CPU per
message per process against 137-145 us reliable (``quad_sim.ros.stage_bench.ring_costs``, three runs). In
real time a sample that needs a repair arrives too late to be used anyway (the newest pose wins, a
missing command is held); on loopback, Fast DDS drops a best-effort sample only if the reader's history
or its shared-memory port overflows. The publishers stay reliable, so a reliable recorder still
receives every sample.

The loop topics are subscribed with ``raw=True`` and published as bytes
(:mod:`.cdr`): same wire format, a fraction of the Python cost.
"""

from __future__ import annotations

__all__ = ["loop_qos", "input_qos", "publisher_qos", "clock_qos", "PUBLISHER_DEPTH"]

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


def input_qos(realtime: bool, depth: int = 10):
    """A node's subscription to a loop input: :func:`loop_qos` in lockstep (a lost sample would stall the
    loop); best effort, keep-last ``depth``, volatile in real time (the module docstring)."""
    from rclpy.qos import ReliabilityPolicy

    qos = loop_qos(depth)
    if realtime:
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    return qos


def clock_qos():
    """``/clock``: keep-last 1 (ROS convention), reliable (matches best-effort and reliable readers)."""
    return loop_qos(1)
