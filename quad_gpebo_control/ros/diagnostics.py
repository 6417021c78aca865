"""What a node says about itself, at a bounded rate: the ``diagnostics`` topic, throttled warnings."""

from __future__ import annotations

import math
import time

from .qos import loop_qos

__all__ = ["Diagnostics", "Throttle"]


class Throttle:
    """At most one call per ``period`` seconds of wall time (for warnings)."""

    def __init__(self, period: float = 1.0):
        self.period = period
        self.last = -math.inf

    def __call__(self) -> bool:
        now = time.monotonic()
        if now - self.last >= self.period:
            self.last = now
            return True
        return False


class Diagnostics:
    """A ``diagnostic_msgs/DiagnosticArray`` of counters, published at most once per ``period`` (wall)."""

    def __init__(self, node, name: str, period: float = 1.0):
        from diagnostic_msgs.msg import DiagnosticArray

        self.node = node
        self.name = name
        self.publisher = node.create_publisher(DiagnosticArray, "diagnostics", loop_qos())
        self.period = period
        self.next = time.monotonic() + period
        self.counters: dict[str, float] = {}
        self.message = "ok"
        self.warn = False

    def publish(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        self.next = time.monotonic() + self.period
        status = DiagnosticStatus(level=DiagnosticStatus.WARN if self.warn else DiagnosticStatus.OK,
                                  name=f"{self.node.get_namespace().rstrip('/')}/{self.name}",
                                  message=self.message, hardware_id="quad_gpebo_control")
        status.values = [KeyValue(key=k, value=f"{v:g}" if isinstance(v, float) else str(v))
                         for k, v in self.counters.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(msg)
