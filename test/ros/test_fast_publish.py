"""The loop's publish (quad_gpebo_control/ros/lifecycle.py, ``fast_publish``): every message counted, every message
a matched reader would get written, nothing written with no reader on a volatile topic."""

from __future__ import annotations

import time

import pytest

from helpers.procs import spin_until
from quad_gpebo_control.ros import codec
from quad_gpebo_control.ros.lifecycle import count_publications
from quad_gpebo_control.ros.qos import loop_qos, publisher_qos

PNS = 1_000_000


@pytest.fixture
def node(ros_env):
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_env.domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("fast_publish_test", context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_counts_all_and_a_matched_reader_gets_every_message_as_published(node):
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy

    pub = node.create_publisher(PoseStamped, "fast_publish/pose", publisher_qos())
    counts = count_publications(node)
    name = pub.topic_name
    for k in range(5):  # nobody listens: counted, not written (a volatile topic)
        pub.publish(codec.POSE.encode(k, PNS, [0.1 * k] * 6))
    assert counts[name] == 5
    got: list = []
    sub = node.create_subscription(PoseStamped, "fast_publish/pose", got.append, loop_qos(100), raw=True)
    assert spin_until(node, lambda: pub.get_subscription_count() == 1 and sub.get_publisher_count() == 1)
    sent = [codec.POSE.encode(k, PNS, [0.1 * k] * 6) for k in range(5, 25)]
    for data in sent:
        pub.publish(data)
    assert spin_until(node, lambda: len(got) >= len(sent))
    time.sleep(0.2)
    spin_until(node, lambda: False, timeout=0.2)
    assert got == sent  # the volatile reader gets exactly what was written after it matched, bytes as sent
    assert counts[name] == 25
    assert pub.qos_profile.durability == DurabilityPolicy.VOLATILE


def test_message_objects_and_transient_local_topics_take_rclpys_path(node):
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    latched = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(PoseStamped, "fast_publish/latched", latched)
    counts = count_publications(node)
    first = codec.POSE.encode(0, PNS, [0.0] * 6)
    pub.publish(first)  # no reader yet: written anyway, for a late one
    msg = PoseStamped()
    msg.header.frame_id = "world"
    pub.publish(msg)  # a message object
    assert counts[pub.topic_name] == 2
    got: list = []
    node.create_subscription(PoseStamped, "fast_publish/latched", got.append, latched, raw=True)
    assert spin_until(node, lambda: len(got) >= 2)
    assert got[0] == first
