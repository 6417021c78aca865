"""``controller`` node: the CNFTSM controller behind ROS topics.

    python -m quad_gpebo_control.ros.controller_node --ros-args --params-file config/paper.yaml -r __ns:=/quad

Subscribes ``estimate/odometry`` and ``estimate/disturbance`` (paired by
stamp) and, with ``timing: realtime`` only, ``pose`` (the time base of the
stale-estimate check; in lockstep it would only cost CPU); publishes
``rotor_speeds`` and ``reference`` stamped with the step they were computed
for, and ``diagnostics``. It never subscribes to ground truth. Parameters:
:class:`~quad_gpebo_control.params.ControllerParams` plus node-local
``timing`` and ``executor``. Changeable while running: the sliding-mode gains
(``position.*``, ``attitude.*``, ``boundary_layer``, ``thrust_floor``: applied
with :meth:`~quad_gpebo_control.controller.Cnftsm.set_gains`), the trajectory
shape (``trajectory.*`` but ``kind``) and ``estimate_timeout``; the command
filter is refused (its state would be lost: restart the node).

At step k the controller calls ``Cnftsm.update(t_k, y, estimate)`` with
``t_k = k / control_rate``, the measured pose ``y`` carried in the odometry,
and the estimated velocity and disturbance, as the offline loop does.

Safe behaviours (all counted on ``diagnostics``)
------------------------------------------------
* A command is never non-finite: if the law yields a non-finite speed, or
  the estimate of a step was unusable (non-finite, wrong frame), the hover
  speed ``sqrt(m g / (4 C_T))`` is sent on all rotors for that step
  (``fallback_steps``). In lockstep this also keeps the loop alive.
* Stale estimates (``timing: realtime``): when a pose arrives and the newest
  estimate is more than ``estimate_timeout`` older (by stamps, i.e. sim
  time), the hover speed is sent for that pose's step (``stale_steps``),
  until estimates return; then the law resumes (its command filter continues
  from where it stopped). Estimates that arrive more than ``estimate_timeout``
  behind the newest pose (a backlog after a stall) are dropped
  (``stale_estimates``). In lockstep the plant waits for every command, so
  estimates cannot go stale.
* A repeated estimate stamp is answered with the cached command and
  reference (idempotent); older stamps are rejected.
"""

from __future__ import annotations

import math
import sys
import time

from quad_gpebo_control.kernels.stages import CompiledController as Cnftsm  # the compiled CNFTSM, one step per message
from quad_gpebo_control.errors import ConfigError, MessageError
from quad_gpebo_control.observers import Estimate
from quad_gpebo_control.params import ControllerParams, node_local_specs
from quad_gpebo_control.control.trajectories import make_trajectory
from quad_gpebo_control.model import RigidBody

from . import topics
from .conversions import accel_from_bytes, odometry_from_bytes, period_ns, pose_stamped_from_bytes, reference_bytes, \
    rotor_speeds_bytes, step_from_bytes, unwrap
from .node_params import STOP_POLL, Diagnostics, InputGate, SchemaParameters, Throttle, count_publications, log_cpu, \
    loop_qos, make_executor, print_report, publisher_qos, run_node, running, spin_for
from .viz import controller_view

NODE_NAME = "controller"
_GAIN_SECTIONS = ("position.", "attitude.", "boundary_layer", "thrust_floor")

EXTRAS = node_local_specs(NODE_NAME)  # quad_gpebo_control.params.NODE_LOCAL


def _make_node_class():
    from geometry_msgs.msg import AccelStamped, PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    class ControllerNode(Node):
        """The controller node (see the module docstring)."""

        def __init__(self):
            super().__init__(NODE_NAME, namespace=topics.DEFAULT_NAMESPACE)

        def configure(self, args=None) -> None:
            self.cfg = SchemaParameters(self, ControllerParams, NODE_NAME, extras=EXTRAS, apply=self._apply,
                                        args=args)
            p = self.cfg.params
            body = RigidBody.from_params(p.model)
            self.controller = Cnftsm(p, body)
            self.rate = p.control_rate
            self.h = 1.0 / self.rate
            self.pns = period_ns(self.rate)
            self.hover = [float(body.hover_speed())] * 4
            self.realtime = self.cfg.extra("timing") == "realtime"

            self.cmd_data, self.ref_data = b"", b""
            qos = loop_qos()
            self.cmd_pub = self.create_publisher(JointState, topics.ROTOR_SPEEDS.name, publisher_qos())
            self.ref_pub = self.create_publisher(MultiDOFJointTrajectory, topics.REFERENCE.name, publisher_qos())
            self.viz = controller_view(self, self.cfg)  # live reference path (ros/viz.py); None when off

            def open_inputs():  # the estimates (the trigger) once our commands reach their readers (InputGate)
                self.create_subscription(Odometry, topics.ESTIMATE_ODOMETRY.name, self._on_odometry, qos, raw=True)
                self.create_subscription(AccelStamped, topics.ESTIMATE_DISTURBANCE.name, self._on_disturbance, qos,
                                         raw=True)
                if self.realtime:  # the stale-estimate time base; lockstep cannot go stale (saves ~60 us/step)
                    self.create_subscription(PoseStamped, topics.POSE.name, self._on_pose, qos, raw=True)

            self.gate = InputGate(self, self.cfg.extra("wait_for_subscribers"), (self.cmd_pub,), (self.ref_pub,),
                                  open_inputs)
            self.diag = Diagnostics(self, NODE_NAME)
            self.warn_throttle = Throttle(1.0)

            self.last_k: int | None = None  # last step a command was computed for
            self.prev_psi: float | None = None
            self.odom_k, self.odom = -1, None  # (y, velocity) or None if unusable
            self.dist_k, self.dist = -1, None
            self.first_pose_k: int | None = None
            self.latest_pose_k = -1
            self.stale = False
            self.stale_k = -1
            self.counts = dict(commands=0, duplicates=0, fallback_steps=0, stale_steps=0, stale_estimates=0,
                               rejected=0)
            self.rejected_by_reason: dict[str, int] = {}
            self.cpu0 = 0.0  # process CPU time at the first step
            # also pays rclpy's first-log cost (~35 ms) now rather than in the loop (later ones ~2 ms)
            self.get_logger().info(f"ready: trajectory {p.trajectory.kind}, {self.cfg.extra('timing')}, "
                                   f"{p.control_rate:g} Hz")

        def _apply(self, new: ControllerParams, changed: set) -> None:
            bad = sorted(n for n in changed if n.startswith("command_filter."))
            if bad:
                raise ConfigError(bad[0], "cannot change while running (restart the node)")
            if any(n.startswith(_GAIN_SECTIONS) for n in changed):
                self.controller.set_gains(new)
            if any(n.startswith("trajectory.") for n in changed):
                self.controller.trajectory = make_trajectory(new.trajectory)

        # ------------------------------------------------------------ callbacks
        def _reject(self, reason: str, text: str) -> None:
            self.counts["rejected"] += 1
            self.rejected_by_reason[reason] = self.rejected_by_reason.get(reason, 0) + 1
            if self.warn_throttle():
                self.get_logger().warning(f"rejected {text}")

        def _stamp(self, msg, topic: str) -> int | None:
            try:
                k = step_from_bytes(msg, self.pns)
            except MessageError as err:
                self._reject(err.reason, f"a {topic} message: {err}")
                return None
            last = self.last_k
            if last is not None and k <= last:
                if k == last:
                    return -1  # duplicate
                self._reject("out_of_order", f"{topic} {k}: already at {last}")
                return None
            return k

        def _on_odometry(self, msg) -> None:
            k = self._stamp(msg, "estimate/odometry")
            if k is None:
                return
            if k == -1:  # the observer repeats a step: repeat our answer (once per pair)
                self.counts["duplicates"] += 1
                self.cmd_pub.publish(self.cmd_data)
                if self.ref_data:
                    self.ref_pub.publish(self.ref_data)
                return
            try:
                _, y, velocity = odometry_from_bytes(msg, self.pns)
                y[5] = unwrap(y[5], self.prev_psi)
                self.odom = (y, velocity)
            except MessageError as err:
                self._reject(err.reason, f"an estimate/odometry message: {err}")
                self.odom = None
            self.odom_k = k
            if self.dist_k == k:
                self._compute(k)

        def _on_disturbance(self, msg) -> None:
            k = self._stamp(msg, "estimate/disturbance")
            if k is None or k == -1:
                return
            try:
                self.dist = accel_from_bytes(msg, self.pns)[1]
            except MessageError as err:
                self._reject(err.reason, f"an estimate/disturbance message: {err}")
                self.dist = None
            self.dist_k = k
            if self.odom_k == k:
                self._compute(k)

        def _on_pose(self, msg) -> None:
            try:  # the whole pose, not only its stamp: a bad pose must not move the stale-estimate time base
                k, _ = pose_stamped_from_bytes(msg, self.pns)
            except MessageError:
                return  # the observer counts bad poses
            if self.first_pose_k is None:
                self.first_pose_k = k
            self.latest_pose_k = max(self.latest_pose_k, k)
            since = self.last_k if self.last_k is not None else self.first_pose_k
            if (k - since) * self.h > self.cfg.params.estimate_timeout and k > self.stale_k:
                if not self.stale:
                    self.stale = True
                    self.get_logger().warning(f"estimates stale at step {k} (newest: {self.last_k}): hovering")
                self.stale_k = k
                self.counts["stale_steps"] += 1
                self._send(k, self.hover, None)

        # ------------------------------------------------------------ the command
        def _compute(self, k: int) -> None:
            if self.realtime and (self.latest_pose_k - k) * self.h > self.cfg.params.estimate_timeout:
                self.counts["stale_estimates"] += 1  # a backlog after a stall: too old to act on
                return
            out = None
            odom, dist = self.odom, self.dist
            if odom is not None and dist is not None:
                y, velocity = odom
                out = self.controller.update(k / self.rate, y, Estimate(velocity=velocity, disturbance=dist))
                omega = out.omega
                if not all(math.isfinite(w) for w in omega):
                    out = None
                    if self.warn_throttle():
                        self.get_logger().error(f"non-finite rotor speeds at step {k}: sending hover speed")
            if out is None:
                omega = self.hover
                self.counts["fallback_steps"] += 1
            else:
                self.prev_psi = odom[0][5]
            self.last_k = k
            if self.stale:
                self.stale = False
                self.get_logger().info(f"estimates are back at step {k}: control resumed")
            if k > self.stale_k:
                self._send(k, omega, out)
            self.counts["commands"] += 1
            if self.counts["commands"] == 1:
                self.cpu0 = time.process_time()

        def _send(self, k: int, omega, out) -> None:
            self.cmd_data = rotor_speeds_bytes(k, self.pns, omega)
            self.cmd_pub.publish(self.cmd_data)  # first: the loop's critical path
            if out is not None:
                self.ref_data = reference_bytes(k, self.pns, out.reference, out.reference_rate)
                self.ref_pub.publish(self.ref_data)
                if self.viz is not None and self.viz.due(k):
                    self.viz.add(k, out.reference[0:3], out.reference[3:6])
            else:
                self.ref_data = b""

        # ------------------------------------------------------------ run
        def run(self) -> int:
            executor = make_executor(self.cfg.extra("executor"))
            executor.add_node(self)
            self.published = count_publications(self)
            diag = self.diag
            try:
                while running():  # ends on SIGINT / SIGTERM (node_params.run_node), between callbacks
                    spin_for(executor, STOP_POLL)
                    if diag.next <= time.monotonic():
                        diag.counters = dict(self.counts, **{f"rejected_{k}": v for k, v in
                                                             self.rejected_by_reason.items()})
                        diag.warn = bool(self.counts["rejected"] or self.counts["fallback_steps"]
                                         or self.counts["stale_steps"])
                        diag.message = "stale estimates: hovering" if self.stale else f"last step {self.last_k}"
                        diag.publish()
            finally:
                log_cpu(self.get_logger(), self.counts["commands"], "commands", self.cpu0)
                print_report(self.report())
            return 0

        def report(self) -> dict:
            """Counts so far (the node runs until stopped, so every report is a partial one)."""
            return dict(node=NODE_NAME, timing=self.cfg.extra("timing"), last_step=self.last_k,
                        counts=dict(self.counts), rejected_by_reason=dict(self.rejected_by_reason),
                        published=dict(getattr(self, "published", {})))

    return ControllerNode


def main(args=None) -> int:
    """Entry point ``controller_node``."""
    return run_node(lambda: _make_node_class()(), args)


__all__ = ["main", "NODE_NAME"]

if __name__ == "__main__":
    sys.exit(main())
