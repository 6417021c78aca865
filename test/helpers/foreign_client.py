"""A plain rclpy process of another stack: it imports nothing of quad_gpebo_control.

    python foreign_client.py --namespace /quad --out got.json [--inject-nan RATE] [--duration S]

Subscribes with the standard message classes to estimate/odometry, estimate/disturbance,
rotor_speeds and, once those have publishers, pose; decodes the fields and writes them per stamp
to ``--out`` (JSON) when the publishers are gone (or after ``--duration``). With ``--inject-nan
RATE`` it also publishes PoseStamped messages full of NaN on the pose topic at RATE Hz. Prints
``subscribed`` at start. It takes its ROS domain from the environment (``ROS_DOMAIN_ID``), as any
ROS 2 process does.
"""

import json
import math
import time

import rclpy
from geometry_msgs.msg import AccelStamped, PoseStamped
from nav_msgs.msg import Odometry
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

import foreign
from foreign import stamp_ns


def _received(got) -> int:
    return sum(len(got[topic]) for topic in ("pose", "odometry", "disturbance", "rotor_speeds"))


def _finite_or_none(values):
    return [v if math.isfinite(v) else None for v in values]


def main():
    ap = foreign.parser()
    ap.add_argument("--inject-nan", type=float, default=0.0)
    ap.add_argument("--duration", type=float, default=60.0)
    a = ap.parse_args()
    ns = a.namespace.rstrip("/")
    rclpy.init()
    node = rclpy.create_node("foreign_client")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    got = {"pose": {}, "odometry": {}, "disturbance": {}, "rotor_speeds": {}, "rotor_names": [],
           "nonfinite_commands": 0, "injected": 0}

    def on_pose(m):
        p, o = m.pose.position, m.pose.orientation
        if all(math.isfinite(v) for v in (p.x, p.y, p.z)):  # our own NaN poses come back to us too
            got["pose"][stamp_ns(m)] = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]

    def on_odom(m):
        t, p = m.twist.twist, m.pose.pose.position
        got["odometry"][stamp_ns(m)] = [p.x, p.y, p.z, t.linear.x, t.linear.y, t.linear.z,
                                      t.angular.x, t.angular.y, t.angular.z]

    def on_dist(m):
        a_ = m.accel
        got["disturbance"][stamp_ns(m)] = [a_.linear.x, a_.linear.y, a_.linear.z,
                                         a_.angular.x, a_.angular.y, a_.angular.z]

    def on_rotors(m):
        values = list(m.velocity)
        if not all(math.isfinite(v) for v in values):
            got["nonfinite_commands"] += 1
        got["rotor_speeds"][stamp_ns(m)] = _finite_or_none(values)
        got["rotor_names"] = list(m.name)

    subs = [node.create_subscription(Odometry, f"{ns}/estimate/odometry", on_odom, qos),
            node.create_subscription(AccelStamped, f"{ns}/estimate/disturbance", on_dist, qos),
            node.create_subscription(JointState, f"{ns}/rotor_speeds", on_rotors, qos)]
    # pose last, once the others are matched: a lockstep plant told to wait for this pose subscriber
    # then starts only when nothing of the run can be missed here (what the project's recorder does too)
    gate = {"settle": None}

    def open_gate():
        if any(s.get_publisher_count() < 1 for s in subs):
            return
        now = time.monotonic()
        gate["settle"] = gate["settle"] or now + 0.5
        if now >= gate["settle"]:
            gate_timer.cancel()
            subs.append(node.create_subscription(PoseStamped, f"{ns}/pose", on_pose, qos))

    gate_timer = node.create_timer(0.02, open_gate)
    if a.inject_nan > 0:
        pub = node.create_publisher(PoseStamped, f"{ns}/pose", qos)
        bad = PoseStamped()
        bad.header.frame_id = "world"
        bad.pose.position.x = bad.pose.position.y = bad.pose.position.z = math.nan
        bad.pose.orientation.w = math.nan

        def inject():
            bad.header.stamp = node.get_clock().now().to_msg()
            pub.publish(bad)
            got["injected"] += 1

        node.create_timer(1.0 / a.inject_nan, inject)
    print("subscribed", flush=True)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    end = time.monotonic() + a.duration
    seen_publisher = False
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
        alive = node.count_publishers(f"{ns}/rotor_speeds") > 0
        seen_publisher = seen_publisher or alive
        if seen_publisher and not alive and got["rotor_speeds"]:
            # what is already delivered: a loaded machine may leave this process a backlog of seconds, so
            # take messages until none came for 0.5 s (at most 30 s)
            quiet, cap = time.monotonic() + 0.5, time.monotonic() + 30
            while time.monotonic() < min(quiet, cap):
                before = _received(got)
                executor.spin_once(timeout_sec=0.05)
                if _received(got) != before:
                    quiet = time.monotonic() + 0.5
            break
    with open(a.out, "w") as f:
        json.dump(got, f)
    for s in subs:
        node.destroy_subscription(s)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
