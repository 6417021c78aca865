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

import sys
import time
from dataclasses import dataclass

from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.ros.loop_node import LoopNode
from quad_gpebo_control.ros.spin import running

from .player import CLOCK_TOPIC, play
from .qos import choose_playback_qos, qos_to_rclpy
from .reader import open_bag
from .recorder_node import message_class

NODE_NAME = "player"


@dataclass(frozen=True)
class PlayerParams:
    """The player's parameters (:data:`quad_gpebo_control.params.NODE_LOCAL` ``['player']``: docs, ranges)."""

    bag_path: str
    rate: float  # playback speed factor
    start_offset: float  # s
    topics: tuple[str, ...]
    loop: bool
    publish_clock: bool
    clock_period: float  # s
    wait_for_subscribers: bool
    wait_timeout: float  # s
    delay: float  # s


class PlayerNode(LoopNode):
    """Plays a bag (see the module docstring)."""

    NODE_NAME, LOCAL_SCHEMA, NAMESPACE, DIAGNOSTICS, ERROR_EXIT = NODE_NAME, PlayerParams, None, False, 1

    def setup(self, p: PlayerParams) -> None:
        if not p.bag_path:
            raise ConfigError("bag_path", "required")

    def _wait(self, seconds: float, until=lambda: False) -> bool:
        """Sleep in slices until ``until()``, a signal or ``seconds`` have passed; True if ``until()``."""
        deadline = time.monotonic() + seconds
        while running() and time.monotonic() < deadline:
            if until():
                return True
            time.sleep(0.02)
        return False

    def run(self) -> int:
        p, log = self.params, self.get_logger()
        with open_bag(p.bag_path) as bag:
            info = bag.info()
            names = [t for t in p.topics if t] or list(info.topics)
            missing = [t for t in names if t not in info.topics]
            if missing:
                raise ConfigError("topics", f"not in the bag: {', '.join(missing)}")
            if p.publish_clock:
                names = [t for t in names if t != CLOCK_TOPIC]
            pubs = {name: self.create_publisher(message_class(info.topics[name].type), name,
                                                qos_to_rclpy(choose_playback_qos(info.topics[name].offered_qos)))
                    for name in names}
            clock_fn = None
            if p.publish_clock:
                clock_pub = self.create_publisher(Clock, CLOCK_TOPIC,
                                                  QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
                clock_msg = Clock()

                def clock_fn(t_ns: int) -> None:
                    clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
                    clock_pub.publish(clock_msg)

            log.info(f"playing {p.bag_path}: {info.message_count} messages, {info.duration_s:.3f} s, "
                     f"{len(pubs)} topics, rate {p.rate}")
            if p.wait_for_subscribers and not self._wait(
                    p.wait_timeout, lambda: all(pub.get_subscription_count() >= 1 for pub in pubs.values())):
                lonely = [n for n, pub in pubs.items() if pub.get_subscription_count() < 1]
                if running() and lonely:
                    log.warning(f"no subscriber after {p.wait_timeout} s on {', '.join(lonely)}; playing")
            self._wait(p.delay)

            def publish(topic: str, data, _t_ns: int) -> None:
                pubs[topic].publish(data if isinstance(data, bytes) else bytes(data))

            stats = play(bag, publish, rate=p.rate, start_offset=p.start_offset, topics=names, loop=p.loop,
                         clock=clock_fn, clock_period=p.clock_period, should_stop=lambda: not running())
        for pub in pubs.values():
            pub.wait_for_all_acked(Duration(seconds=2))
        log.info(f"played {stats.total} messages in {stats.wall_s:.3f} s ({stats.loops} passes, "
                 f"max lateness {stats.max_late_s * 1e3:.1f} ms, started at monotonic {stats.started:.6f} s)"
                 + (" - stopped" if stats.stopped else ""))
        return 0


def main(args=None) -> int:
    """Entry point (``player_node``). Returns 0, or 1 on an error."""
    return PlayerNode.main(args)


if __name__ == "__main__":
    sys.exit(main())
