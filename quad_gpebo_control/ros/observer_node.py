"""``observer`` node: GPEBO / ESO / none behind ROS topics.

    python -m quad_gpebo_control.ros.observer_node --ros-args --params-file config/paper.yaml \\
        -r __ns:=/quad -p kind:=gpebo

Subscribes ``pose`` and ``rotor_speeds``; publishes ``estimate/odometry``
(the measured pose + estimated twist, body frame) and
``estimate/disturbance`` (estimated eta_2), both stamped with the stamp of
the pose they were computed from, and ``diagnostics``. Parameters:
:class:`~quad_gpebo_control.params.ObserverParams` (``kind`` is read-only;
``gpebo.gamma``, ``gpebo.rho`` and ``eso.bandwidth`` can be changed while
running), plus node-local ``timing`` (``lockstep`` | ``realtime``, as the
plant) and ``executor``.

Pairing pose and command
------------------------
The estimate at pose ``k`` needs the rotor speeds held over ``[t_{k-1},
t_k]``, i.e. the command stamped ``t_{k-1}``. The two arrive from different
publishers in no guaranteed order, so pose ``k`` waits until command
``k-1`` is there (the first pose resets the observer). Then
:meth:`quad_gpebo_control.simulation.ObserverStage.step` runs exactly as in
the offline loop. In ``realtime`` a pose whose command is not there yet is
processed at once with the newest older command (what the plant holds).
In either mode, a newer pose (or a repeat of the waiting one, in lockstep:
the plant resends after 1 s) while one is waiting means the command was
lost: the waiting pose is processed with the newest older command
(``held_commands`` counter).

Rejected, never reaching the observer (throttled warning + counter on
``diagnostics``): unreadable or non-finite messages, wrong frames, stamps
that are not a step, out-of-order poses. A repeated pose stamp that was
already processed is answered with the cached estimate (idempotent).
"""

from __future__ import annotations

import sys
import time
from collections import deque

from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.observers import gains_of, make_observer
from quad_gpebo_control.observers.stage import ObserverStage
from quad_gpebo_control.params import ObserverParams, node_local_specs

from . import topics
from .conversions import accel_bytes, odometry_bytes, period_ns, pose_stamped_from_bytes, rotor_speeds_from_bytes, \
    unwrap
from .node_params import STOP_POLL, Diagnostics, InputGate, SchemaParameters, Throttle, count_publications, log_cpu, \
    loop_qos, make_executor, print_report, publisher_qos, run_node, running, spin_for

NODE_NAME = "observer"
COMMAND_MEMORY = 64  # commands kept for pairing
MAX_PENDING = 32  # lockstep: poses waiting for their command before the oldest is taken as lost

EXTRAS = node_local_specs(NODE_NAME)  # quad_gpebo_control.params.NODE_LOCAL


def _make_node_class():
    from geometry_msgs.msg import AccelStamped, PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    class ObserverNode(Node):
        """The observer node (see the module docstring)."""

        def __init__(self):
            super().__init__(NODE_NAME, namespace=topics.DEFAULT_NAMESPACE)

        def configure(self, args=None) -> None:
            self.cfg = SchemaParameters(self, ObserverParams, NODE_NAME, extras=EXTRAS, apply=self._apply,
                                        args=args)
            p = self.cfg.params
            nominal = RigidBody.from_params(p.model)
            self.stage = ObserverStage(make_observer(p, nominal.drag), nominal)
            self.pns = period_ns(p.control_rate)
            self.lockstep = self.cfg.extra("timing") == "lockstep"

            self.odom_data, self.dist_data = b"", b""
            self.odom_pub = self.create_publisher(Odometry, topics.ESTIMATE_ODOMETRY.name, publisher_qos())
            self.dist_pub = self.create_publisher(AccelStamped, topics.ESTIMATE_DISTURBANCE.name, publisher_qos())
            # every pose and command is needed (the filters integrate them): a deep queue, so that a
            # burst (a replayed bag, a stalled machine) is processed late rather than dropped
            inputs = loop_qos(1000)
            self.create_subscription(JointState, topics.ROTOR_SPEEDS.name, self._on_command, inputs, raw=True)
            # the pose (the trigger) once our estimates reach their readers (node_params.InputGate)
            self.gate = InputGate(self, self.cfg.extra("wait_for_subscribers"), (self.odom_pub, self.dist_pub), (),
                                  lambda: self.create_subscription(PoseStamped, topics.POSE.name, self._on_pose,
                                                                   inputs, raw=True))
            self.diag = Diagnostics(self, NODE_NAME)
            self.warn_throttle = Throttle(1.0)

            self.last_k: int | None = None  # last pose processed
            self.prev_psi: float | None = None
            # lockstep: poses waiting for the command held before them, oldest first. With the plant
            # at most one waits; a replayed bag may deliver pose k+1 before command k-1 arrives
            self.pending: deque[tuple[int, list]] = deque()
            self.commands: dict[int, list] = {}
            self.counts = dict(estimates=0, duplicates=0, held_commands=0, gaps=0, rejected=0)
            self.rejected_by_reason: dict[str, int] = {}
            self.cpu0 = 0.0  # process CPU time at the first step
            # also pays rclpy's first-log cost (~35 ms) now rather than in the loop (later ones ~2 ms)
            self.get_logger().info(f"ready: kind {p.kind}, {self.cfg.extra('timing')}, {p.control_rate:g} Hz")

        def _apply(self, new: ObserverParams, changed: set) -> None:
            if any(name.startswith(new.kind + ".") for name in changed):
                self.stage.observer.set_gains(*gains_of(new))

        # ------------------------------------------------------------ callbacks
        def _reject(self, reason: str, text: str) -> None:
            self.counts["rejected"] += 1
            self.rejected_by_reason[reason] = self.rejected_by_reason.get(reason, 0) + 1
            if self.warn_throttle():
                self.get_logger().warning(f"rejected {text}")

        def _on_pose(self, msg) -> None:
            try:
                k, y = pose_stamped_from_bytes(msg, self.pns)
            except MessageError as err:
                self._reject(err.reason, f"a pose message: {err}")
                return
            last = self.last_k
            if last is not None and k <= last:
                if k == last:
                    self.counts["duplicates"] += 1
                    self.odom_pub.publish(self.odom_data)
                    self.dist_pub.publish(self.dist_data)
                else:
                    self._reject("out_of_order", f"pose {k}: already at {last}")
                return
            pending = self.pending
            if pending and k == pending[-1][0]:  # the plant republished: the command we wait for was lost
                while pending:
                    self._process(*pending.popleft(), hold=True)
                return
            if pending and k < pending[-1][0]:
                self._reject("out_of_order", f"pose {k}: pose {pending[-1][0]} is waiting")
                return
            y[5] = unwrap(y[5], self.prev_psi)
            self.prev_psi = y[5]
            if self.last_k is None and not pending:
                self._process(k, y, hold=False)
            elif not self.lockstep:
                self._process(k, y, hold=True)
            else:
                pending.append((k, y))
                self._drain()
                while len(pending) > MAX_PENDING:  # the oldest pose's command was lost
                    self._process(*pending.popleft(), hold=True)
                    self._drain()

        def _on_command(self, msg) -> None:
            try:
                j, omega = rotor_speeds_from_bytes(msg, self.pns)
            except MessageError as err:
                self._reject(err.reason, f"a rotor_speeds message: {err}")
                return
            commands = self.commands
            commands[j] = omega
            if len(commands) > COMMAND_MEMORY:
                for old in sorted(commands)[:-COMMAND_MEMORY // 2]:
                    del commands[old]
            self._drain()

        def _drain(self) -> None:
            """Estimate, in order, every waiting pose whose held command has arrived."""
            pending = self.pending
            while pending:
                omega = self.commands.get(pending[0][0] - 1)
                if omega is None:
                    return
                k, y = pending.popleft()
                self._process(k, y, omega=omega)

        # ------------------------------------------------------------ the estimate
        def _held(self, k: int):
            older = [j for j in self.commands if j < k]
            return self.commands[max(older)] if older else None

        def _process(self, k: int, y: list, *, omega=None, hold: bool = False) -> None:
            if hold and self.last_k is not None:
                omega = self.commands.get(k - 1)
                if omega is None:
                    omega = self._held(k)
                    self.counts["held_commands"] += 1
                    if self.lockstep and self.warn_throttle():  # in realtime a late command is routine
                        self.get_logger().warning(f"no command for step {k - 1}: using the newest older one"
                                                  if omega is not None else
                                                  f"no command before step {k}: observer reset")
            if self.last_k is not None and k != self.last_k + 1:
                self.counts["gaps"] += 1
            est = self.stage.step(y, omega)
            pns = self.pns
            self.odom_data = odometry_bytes(k, pns, y, est.velocity)
            self.odom_pub.publish(self.odom_data)
            self.dist_data = accel_bytes(k, pns, est.disturbance)
            self.dist_pub.publish(self.dist_data)
            self.commands.pop(k - 2, None)
            self.last_k = k
            self.counts["estimates"] += 1
            if self.counts["estimates"] == 1:
                self.cpu0 = time.process_time()

        # ------------------------------------------------------------ run
        def run(self) -> int:
            executor = make_executor(self.cfg.extra("executor"))
            executor.add_node(self)
            self.published = count_publications(self)
            diag = self.diag
            try:
                while running():  # ends on SIGINT / SIGTERM (node_params.run_node), between callbacks
                    spin_for(executor, STOP_POLL)
                    if diag.next <= _now():
                        diag.counters = dict(self.counts, **{f"rejected_{k}": v for k, v in
                                                             self.rejected_by_reason.items()})
                        diag.warn = bool(self.counts["rejected"] or self.counts["held_commands"])
                        diag.message = f"kind {self.cfg.params.kind}, last step {self.last_k}"
                        diag.publish()
            finally:
                log_cpu(self.get_logger(), self.counts["estimates"], "estimates", self.cpu0)
                print_report(self.report())
            return 0

        def report(self) -> dict:
            """Counts so far (the node runs until stopped, so every report is a partial one)."""
            return dict(node=NODE_NAME, kind=self.cfg.params.kind, timing=self.cfg.extra("timing"),
                        last_step=self.last_k, counts=dict(self.counts),
                        rejected_by_reason=dict(self.rejected_by_reason),
                        published=dict(getattr(self, "published", {})))

    return ObserverNode


def _now() -> float:
    import time

    return time.monotonic()


def main(args=None) -> int:
    """Entry point ``observer_node``."""
    return run_node(lambda: _make_node_class()(), args)


__all__ = ["main", "NODE_NAME"]

if __name__ == "__main__":
    sys.exit(main())
