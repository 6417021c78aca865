"""Write an offline run (a :class:`~quad_sim.offline.simulation.RunLog`) as a rosbag2 bag.

The bag holds the same topics, types, frames and stamps a run through the
nodes records (see :mod:`quad_gpebo_control.ros.topics`), encoded by the same
table (:mod:`quad_gpebo_control.ros.codec`), so offline runs and node runs
are evaluated, replayed and shared the same way (no ROS graph, no rclpy).
"""

from __future__ import annotations

from pathlib import Path

from quad_gpebo_control.ros import codec, topics
from ..offline.simulation import RunLog
from quad_gpebo_control.bag.writer import BagWriter

__all__ = ["write_run"]


def write_run(log: RunLog, path: str | Path, rate: float, *, run: int = 0, namespace: str = "/quad",
              storage: str = "mcap", every: int = 1, scheme: str | None = None) -> Path:
    """Write run ``run`` of ``log`` (sampled at ``rate`` Hz) to a new bag at ``path``.

    ``every`` keeps one step in ``every`` (decimation, e.g. for a small sample bag).
    """
    period = codec.period_ns(rate)

    def name(topic) -> str:
        return topic.name if topic.name.startswith("/") else f"{namespace.rstrip('/')}/{topic.name}"

    def values(k: int) -> dict:
        """The core values of each topic at step ``k``."""
        state = log.state[k, run].tolist()
        pose = state[:6]
        return {topics.CLOCK: (), topics.POSE: (pose,), topics.GROUND_TRUTH_ODOMETRY: (pose, state[6:]),
                topics.GROUND_TRUTH_DISTURBANCE: (log.disturbance[k, run].tolist(),),
                topics.ESTIMATE_ODOMETRY: (pose, log.velocity_hat[k, run].tolist()),
                topics.ESTIMATE_DISTURBANCE: (log.disturbance_hat[k, run].tolist(),),
                topics.ROTOR_SPEEDS: (log.omega[k, run].tolist(),),
                topics.REFERENCE: (log.reference[k, run].tolist(), log.reference_rate[k, run].tolist())}

    order = list(values(0))
    with BagWriter(path, storage=storage) as bag:
        bag.set_custom_data("quad_gpebo_control.scheme", scheme or log.scheme)
        for topic in order:
            bag.add_topic(name(topic), topic.type)
        for k in range(0, len(log.t), every):
            t_ns = k * period
            for topic, args in values(k).items():
                bag.write(name(topic), t_ns, codec.CODECS[topic].encode(k, period, *args))
    return Path(path)
