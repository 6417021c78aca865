"""A tiny rclpy publisher or subscriber, run as a child process by test_dds_traffic.

    python dds_pubsub.py pub|sub --duration S [--apply-defaults]

``--apply-defaults`` calls ``apply_dds_defaults()`` on ``os.environ`` inside
this process before ``rclpy.init()`` (the way every node's main() does). The
subscriber prints one JSON line ``{"received": N}`` when it ends.
"""

import argparse
import json
import os
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("role", choices=["pub", "sub"])
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--apply-defaults", action="store_true")
    args = parser.parse_args()

    if args.apply_defaults:
        from quad_gpebo_control.ros.dds import apply_dds_defaults

        apply_dds_defaults(os.environ)

    import rclpy
    from std_msgs.msg import String

    rclpy.init()
    node = rclpy.create_node(f"dds_traffic_{args.role}")
    received = 0

    def on_message(_msg):
        nonlocal received
        received += 1

    if args.role == "pub":
        pub = node.create_publisher(String, "dds_traffic_probe", 10)
        count = 0

        def tick():
            nonlocal count
            count += 1
            pub.publish(String(data=f"probe {count}"))

        node.create_timer(0.02, tick)
    else:
        node.create_subscription(String, "dds_traffic_probe", on_message, 10)

    deadline = time.monotonic() + args.duration
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if args.role == "sub":
        print(json.dumps({"received": received}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
