"""``player`` node: republishes a bag with its recorded timing.

    python -m quad_gpebo_control.bag.player_node --ros-args \\
        -p bag_path:=bags/run-20260101T000000Z -p rate:=2.0 -p publish_clock:=true

Parameters: ``bag_path`` (required), ``rate`` (1.0, > 0), ``start_offset``
(0.0 s of bag time skipped), ``topics`` (default all; absolute names as in the
bag), ``loop`` (false), ``publish_clock`` (false: publish ``/clock`` from the
bag's timeline instead of replaying the recorded ``/clock``; ``clock_period``
0.01 s of bag time between ticks in gaps), ``wait_for_subscribers`` (false:
before starting, wait up to ``wait_timeout`` = 10 s until every replay
publisher has a subscriber), ``delay`` (0.0 s before starting).

The recorded CDR bytes are published as they are (rclpy >= 7 ``Publisher.publish``
accepts ``bytes``: no deserialisation). Topic names are the absolute names
stored in the bag (``--ros-args -r /quad/pose:=/other/pose`` remaps them).
Each topic is published with the offered QoS stored in the bag
(:func:`~quad_gpebo_control.bag.qos.choose_playback_qos`: reliable /
transient-local only if every recorded publisher was, keep-last depth >= 1000).
At the end every reliable publisher waits (<= 2 s) until its data are
acknowledged, so the last messages are not lost when the process exits.
SIGINT/SIGTERM stop the playback between two messages.
"""

from __future__ import annotations

import os
import signal
import sys
import time

NODE_NAME = "player"


def main(args=None) -> int:
    """Entry point (``player_node``). Returns 0, or 1 on an error."""
    from quad_gpebo_control.ros.dds import apply_dds_defaults

    apply_dds_defaults(os.environ)
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from quad_gpebo_control.errors import ConfigError, QuadGpeboError
    from quad_gpebo_control.ros.node_params import check_local_parameters

    from .player import CLOCK_TOPIC, play
    from .qos import choose_playback_qos, qos_to_rclpy
    from .reader import open_bag
    from .recorder_node import message_class

    stop = {"signal": 0}

    def on_signal(signum, _frame):
        stop["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    status = 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node(NODE_NAME)
        check_local_parameters(node, NODE_NAME)  # params.NODE_LOCAL['player']: typed, one-line errors
        p = node.declare_parameter
        bag_path = p("bag_path", "").value
        rate = float(p("rate", 1.0).value)
        start_offset = float(p("start_offset", 0.0).value)
        topics = [t for t in (p("topics", [""]).value or []) if t] or None
        loop = bool(p("loop", False).value)
        publish_clock = bool(p("publish_clock", False).value)
        clock_period = float(p("clock_period", 0.01).value)
        wait_subs = bool(p("wait_for_subscribers", False).value)
        wait_timeout = float(p("wait_timeout", 10.0).value)
        delay = float(p("delay", 0.0).value)
        if not bag_path:
            raise ConfigError("bag_path", "required")
        if not rate > 0:
            raise ConfigError("rate", f"must be > 0, got {rate}")
        if start_offset < 0:
            raise ConfigError("start_offset", f"must be >= 0, got {start_offset}")
        if not clock_period > 0:
            raise ConfigError("clock_period", f"must be > 0, got {clock_period}")
        log = node.get_logger()

        with open_bag(bag_path) as bag:
            info = bag.info()
            names = list(info.topics) if topics is None else topics
            missing = [t for t in names if t not in info.topics]
            if missing:
                raise ConfigError("topics", f"not in the bag: {', '.join(missing)}")
            if publish_clock:
                names = [t for t in names if t != CLOCK_TOPIC]
            pubs = {}
            for name in names:
                t = info.topics[name]
                qos = qos_to_rclpy(choose_playback_qos(t.offered_qos))
                pubs[name] = node.create_publisher(message_class(t.type), name, qos)
            clock_fn = None
            if publish_clock:
                from rosgraph_msgs.msg import Clock

                clock_pub = node.create_publisher(
                    Clock, CLOCK_TOPIC, QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
                clock_msg = Clock()

                def clock_fn(t_ns: int) -> None:
                    clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
                    clock_pub.publish(clock_msg)

            log.info(f"playing {bag_path}: {info.message_count} messages, {info.duration_s:.3f} s, "
                     f"{len(pubs)} topics, rate {rate}")
            if wait_subs:
                deadline = time.monotonic() + wait_timeout
                while not stop["signal"] and any(p.get_subscription_count() < 1 for p in pubs.values()):
                    if time.monotonic() > deadline:
                        lonely = [n for n, p in pubs.items() if p.get_subscription_count() < 1]
                        log.warning(f"no subscriber after {wait_timeout} s on {', '.join(lonely)}; playing")
                        break
                    time.sleep(0.02)
            end_delay = time.monotonic() + delay
            while not stop["signal"] and time.monotonic() < end_delay:
                time.sleep(0.02)

            def publish(topic: str, data, _t_ns: int) -> None:
                pubs[topic].publish(data if isinstance(data, bytes) else bytes(data))

            stats = play(bag, publish, rate=rate, start_offset=start_offset, topics=names,
                         loop=loop, clock=clock_fn, clock_period=clock_period,
                         should_stop=lambda: bool(stop["signal"]) or not rclpy.ok())
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=2))
        log.info(f"played {stats.total} messages in {stats.wall_s:.3f} s ({stats.loops} passes, "
                 f"max lateness {stats.max_late_s * 1e3:.1f} ms, started at monotonic {stats.started:.6f} s)"
                 + (" - stopped" if stats.stopped else ""))
    except QuadGpeboError as exc:
        print(f"error: {exc}", file=sys.stderr)
        status = 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == "__main__":
    sys.exit(main())
