"""Write an offline run (a :class:`~quad_gpebo_control.simulation.RunLog`) as a rosbag2 bag.

The bag holds the same topics, types, frames and stamps a run through the
nodes records (see :mod:`quad_gpebo_control.ros.topics`), so offline runs and
node runs are evaluated, replayed and shared the same way. Messages are built
with the rclpy message classes and :mod:`~quad_gpebo_control.ros.conversions`,
and serialised with ``rclpy.serialization`` (no ROS graph, no ``rclpy.init``).
"""

from __future__ import annotations

from pathlib import Path

from ..ros import conversions as conv
from ..ros import topics
from ..simulation import RunLog
from .writer import BagWriter

__all__ = ["write_run"]


def write_run(log: RunLog, path: str | Path, rate: float, *, run: int = 0, namespace: str = "/quad",
              storage: str = "mcap", every: int = 1, scheme: str | None = None) -> Path:
    """Write run ``run`` of ``log`` (sampled at ``rate`` Hz) to a new bag at ``path``.

    ``every`` keeps one step in ``every`` (decimation, e.g. for a small sample bag).
    """
    from builtin_interfaces.msg import Time  # noqa: F401  (ensures the message packages import)
    from geometry_msgs.msg import AccelStamped, PoseStamped, Transform, Twist
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

    period = conv.period_ns(rate)

    def name(topic) -> str:
        return topic.name if topic.name.startswith("/") else f"{namespace.rstrip('/')}/{topic.name}"

    msgs = {topics.CLOCK: Clock(), topics.POSE: PoseStamped(), topics.GROUND_TRUTH_ODOMETRY: Odometry(),
            topics.GROUND_TRUTH_DISTURBANCE: AccelStamped(), topics.ESTIMATE_ODOMETRY: Odometry(),
            topics.ESTIMATE_DISTURBANCE: AccelStamped(), topics.ROTOR_SPEEDS: JointState(),
            topics.REFERENCE: conv.new_reference(MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint, Transform,
                                                 Twist)}
    with BagWriter(path, storage=storage) as bag:
        bag.set_custom_data("quad_gpebo_control.scheme", scheme or log.scheme)
        for topic in msgs:
            bag.add_topic(name(topic), topic.type)
        for k in range(0, len(log.t), every):
            state = log.state[k, run].tolist()
            pose, velocity = state[:6], state[6:]
            conv.fill_clock(msgs[topics.CLOCK], k, period)
            conv.fill_pose_stamped(msgs[topics.POSE], k, period, pose)
            conv.fill_odometry(msgs[topics.GROUND_TRUTH_ODOMETRY], k, period, pose, velocity)
            conv.fill_accel(msgs[topics.GROUND_TRUTH_DISTURBANCE], k, period, log.disturbance[k, run].tolist())
            conv.fill_odometry(msgs[topics.ESTIMATE_ODOMETRY], k, period, pose, log.velocity_hat[k, run].tolist())
            conv.fill_accel(msgs[topics.ESTIMATE_DISTURBANCE], k, period, log.disturbance_hat[k, run].tolist())
            conv.fill_rotor_speeds(msgs[topics.ROTOR_SPEEDS], k, period, log.omega[k, run].tolist())
            conv.fill_reference(msgs[topics.REFERENCE], k, period, log.reference[k, run].tolist(),
                                log.reference_rate[k, run].tolist())
            t_ns = k * period
            for topic, msg in msgs.items():
                bag.write(name(topic), t_ns, serialize_message(msg))
    return Path(path)
