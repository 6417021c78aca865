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

The pairing by stamp and the stale check are :class:`.sync.EstimatePairing`.
"""

from __future__ import annotations

import math
import sys

from geometry_msgs.msg import AccelStamped, PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from quad_gpebo_control.control.trajectories import make_trajectory
from quad_gpebo_control.errors import ConfigError, MessageError
from quad_gpebo_control.kernels.stages import CompiledController as Cnftsm  # the compiled CNFTSM, one step per message
from quad_gpebo_control.frames import unwrap
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.observers import Estimate
from quad_gpebo_control.params import ControllerParams

from . import codec, topics
from .codec import period_ns
from .loop_node import LoopNode
from .node_params import InputGate, loop_qos, publisher_qos
from .sync import DUPLICATE, OLD, EstimatePairing
from .viz import controller_view

NODE_NAME = "controller"
_GAIN_SECTIONS = ("position.", "attitude.", "boundary_layer", "thrust_floor")


class ControllerNode(LoopNode):
    """The controller node (see the module docstring)."""

    NODE_NAME, SCHEMA, STEP_COUNT = NODE_NAME, ControllerParams, "commands"
    COUNTS = ("commands", "duplicates", "fallback_steps", "stale_steps", "stale_estimates", "rejected")

    def setup(self, p: ControllerParams) -> None:
        body = RigidBody.from_params(p.model)
        self.controller = Cnftsm(p, body)
        self.rate = p.control_rate
        self.pns = period_ns(self.rate)
        self.hover = [float(body.hover_speed())] * 4
        self.realtime = self.extra("timing") == "realtime"
        self.sync = EstimatePairing(1.0 / self.rate, lambda: self.params.estimate_timeout, self.counts)
        self.prev_psi: float | None = None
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

        self.gate = InputGate(self, self.extra("wait_for_subscribers"), (self.cmd_pub,), (self.ref_pub,), open_inputs)
        # also pays rclpy's first-log cost (~35 ms) now rather than in the loop (later ones ~2 ms)
        self.get_logger().info(f"ready: trajectory {p.trajectory.kind}, {self.extra('timing')}, "
                               f"{p.control_rate:g} Hz")

    def apply_params(self, new: ControllerParams, changed: set) -> None:
        bad = sorted(n for n in changed if n.startswith("command_filter."))
        if bad:
            raise ConfigError(bad[0], "cannot change while running (restart the node)")
        if any(n.startswith(_GAIN_SECTIONS) for n in changed):
            self.controller.set_gains(new)
        if any(n.startswith("trajectory.") for n in changed):
            self.controller.trajectory = make_trajectory(new.trajectory)

    # ------------------------------------------------------------ messages -> core
    def _stamp(self, msg, topic: str) -> tuple[int | None, str]:
        k = self.decode(codec.step, msg, f"a {topic} message")
        if k is None:
            return None, OLD
        kind = self.sync.stamp(k)
        if kind == OLD:
            self.reject("out_of_order", f"{topic} {k}: already at {self.sync.last_k}")
            return None, OLD
        return k, kind

    def _on_odometry(self, msg) -> None:
        k, kind = self._stamp(msg, "estimate/odometry")
        if kind == DUPLICATE:  # the observer repeats a step: repeat our answer (once per pair)
            self.counts["duplicates"] += 1
            self.cmd_pub.publish(self.cmd_data)
            if self.ref_data:
                self.ref_pub.publish(self.ref_data)
        if k is None or kind == DUPLICATE:
            return
        odom = self.decode(codec.ODOMETRY.decode, msg, "an estimate/odometry message")  # (k, y, velocity)
        if odom is not None:
            _, y, velocity = odom
            y[5] = unwrap(y[5], self.prev_psi)
            odom = (y, velocity)
        if self.sync.odometry(k, odom) is not None:
            self._compute(k)

    def _on_disturbance(self, msg) -> None:
        k, kind = self._stamp(msg, "estimate/disturbance")
        if k is None or kind == DUPLICATE:
            return
        dist = self.decode(codec.DISTURBANCE.decode, msg, "an estimate/disturbance message")
        if self.sync.disturbance(k, dist if dist is None else dist[1]) is not None:
            self._compute(k)

    def _on_pose(self, msg) -> None:
        try:  # the whole pose, not only its stamp: a bad pose must not move the stale-estimate time base
            k, _ = codec.POSE.decode(msg, self.pns)
        except MessageError:
            return  # the observer counts bad poses
        if self.sync.pose(k):
            if not self.sync.stale:
                self.sync.stale = True
                self.get_logger().warning(f"estimates stale at step {k} (newest: {self.sync.last_k}): hovering")
            self._send(k, self.hover, None)

    # ------------------------------------------------------------ core -> messages
    def _compute(self, k: int) -> None:
        if self.realtime and self.sync.too_old(k):  # a backlog after a stall: too old to act on
            return
        out = None
        odom, dist = self.sync.odom, self.sync.dist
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
        send = self.sync.computed(k)
        if self.sync.stale:
            self.sync.stale = False
            self.get_logger().info(f"estimates are back at step {k}: control resumed")
        if send:
            self._send(k, omega, out)
        self.count_step()

    def _send(self, k: int, omega, out) -> None:
        self.cmd_data = codec.ROTOR_SPEEDS.encode(k, self.pns, omega)
        self.cmd_pub.publish(self.cmd_data)  # first: the loop's critical path
        if out is not None:
            self.ref_data = codec.REFERENCE.encode(k, self.pns, out.reference, out.reference_rate)
            self.ref_pub.publish(self.ref_data)
            if self.viz is not None and self.viz.due(k):
                self.viz.add(k, out.reference[0:3], out.reference[3:6])
        else:
            self.ref_data = b""

    # ------------------------------------------------------------ diagnostics, report
    def diagnostics_warn(self) -> bool:
        return bool(self.counts["rejected"] or self.counts["fallback_steps"] or self.counts["stale_steps"])

    def diagnostics_message(self) -> str:
        return "stale estimates: hovering" if self.sync.stale else f"last step {self.sync.last_k}"

    def report_fields(self) -> dict:
        return dict(timing=self.extra("timing"), last_step=self.sync.last_k)


def main(args=None) -> int:
    """Entry point ``controller_node``."""
    return ControllerNode.main(args)


__all__ = ["main", "NODE_NAME", "ControllerNode"]

if __name__ == "__main__":
    sys.exit(main())
