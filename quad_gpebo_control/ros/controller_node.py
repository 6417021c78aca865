"""``controller`` node: the CNFTSM controller behind ROS topics.

    python -m quad_gpebo_control.ros.controller_node --ros-args --params-file config/paper.yaml -r __ns:=/quad

At step k, ``Cnftsm.update(t_k, y, estimate)`` (``t_k = k / control_rate``) on the pose carried in
``estimate/odometry`` and the estimates (``estimate/odometry`` + ``estimate/disturbance``, paired by
stamp), as the offline loop does; publishes ``rotor_speeds`` and ``reference`` stamped k. With
``timing: realtime`` it also reads ``pose``, the stale-estimate time base. Every parameter the schema
does not mark read-only changes at run time (gains, guards, command filter ``natural_frequency`` and
``damping``, trajectory shape, ``estimate_timeout``): :meth:`ControllerNode.apply_params`. Pairing, stale
check and hover fallbacks: :class:`.sync.EstimatePairing`.

Fail safe (``actuator.mode: limited``, the default): no published speed is outside ``[rotor_speed_min,
rotor_speed_max]`` (a speed outside is clamped and counted, ``clamped``); a step whose demand (the
allocation's ``w_i^2`` of the law's U) is beyond the limits on some rotor is counted (``saturated_steps``,
per rotor in the report's ``saturated_per_rotor``) and warned (throttled); either makes the diagnostics WARN.
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import AccelStamped, PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from quad_gpebo_control.control.allocation import squared_speeds
from quad_gpebo_control.control.plausibility import AuthorityCheck, authority
from quad_gpebo_control.control.trajectories import make_trajectory
from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.frames import unwrap
from quad_gpebo_control.kernels.stages import CompiledController as Cnftsm  # the compiled CNFTSM, one step per message
from quad_gpebo_control.model import RigidBody, mixer
from quad_gpebo_control.observers import Estimate
from quad_gpebo_control.params import ControllerParams

from . import codec, topics
from .codec import period_ns
from .gate import InputGate
from .loop_node import LoopNode
from .qos import publisher_qos
from .sync import EstimatePairing
from .viz import controller_view

NODE_NAME = "controller"


class ControllerNode(LoopNode):
    """The controller node (see the module docstring)."""

    NODE_NAME, SCHEMA, STEP_COUNT = NODE_NAME, ControllerParams, "commands"
    OWNED_INPUTS = (topics.ESTIMATE_ODOMETRY.name, topics.ESTIMATE_DISTURBANCE.name)
    COUNTS = ("commands", "duplicates", "fallback_steps", "stale_steps", "stale_estimates", "rejected",
              "saturated_steps", "clamped", "implausible_estimates")
    WARN_COUNTS = ("rejected", "fallback_steps", "stale_steps", "saturated_steps", "clamped", "implausible_estimates")

    def setup(self, p: ControllerParams) -> None:
        self.rotor_codec = codec.rotor_speeds_codec(p.rotors.order)  # the topic's rotor numbering
        body = RigidBody.from_params(p.model)
        self.controller = Cnftsm(p, body)
        self.controller.warm()  # its kernel now, not in the first steps of the run
        self.rate, self.pns = p.control_rate, period_ns(p.control_rate)
        self.hover = [float(body.hover_speed())] * 4
        self.body = body
        a = p.actuator
        self.limits = (a.rotor_speed_min, a.rotor_speed_max) if a.mode == "limited" else None
        self.saturated_per_rotor = [0, 0, 0, 0]
        # estimated disturbance torques beyond the rotors' authority: a wrong rotor order (control/plausibility.py)
        self.authority = AuthorityCheck(authority(p.model, a.rotor_speed_max) if a.mode == "limited" else None)
        self.sync = EstimatePairing(1.0 / self.rate, lambda: self.params.estimate_timeout, self.counts, io=self,
                                    log=self.get_logger(), hover=self.hover, realtime=self.realtime)
        self.cmd_data, self.ref_data = b"", b""
        self.cmd_pub = self.create_publisher(JointState, topics.ROTOR_SPEEDS.name, publisher_qos())
        self.ref_pub = self.create_publisher(MultiDOFJointTrajectory, topics.REFERENCE.name, publisher_qos())
        self.viz = controller_view(self, self.cfg)  # live reference path (ros/viz.py); None when off
        self.wrench_pubs = ((self.create_publisher(WrenchStamped, topics.WRENCH_DEMANDED.name, publisher_qos()),
                             self.create_publisher(WrenchStamped, topics.WRENCH_ACHIEVED.name, publisher_qos()))
                            if self.extra("wrench") else None)
        self.gate = InputGate(self, self.extra("wait_for_subscribers"), (self.cmd_pub,), (self.ref_pub,),
                              self.open_inputs)
        # also pays rclpy's first-log cost (~35 ms) now rather than in the loop (later ones ~2 ms)
        self.get_logger().info(f"ready: trajectory {p.trajectory.kind}, {self.extra('timing')}, "
                               f"{p.control_rate:g} Hz")

    def open_inputs(self) -> None:
        """The estimates (the trigger), once our commands reach their readers (:class:`~.gate.InputGate`)."""
        self.subscribe_input(Odometry, topics.ESTIMATE_ODOMETRY.name, self._on_odometry)
        self.subscribe_input(AccelStamped, topics.ESTIMATE_DISTURBANCE.name, self._on_disturbance)
        if self.realtime:  # the stale-estimate time base; lockstep cannot go stale (saves ~60 us/step)
            self.subscribe_input(PoseStamped, topics.POSE.name, self._on_pose)

    def apply_params(self, new: ControllerParams, changed: set) -> None:
        """Apply an accepted change of writable parameters (the read-only ones rclpy refuses).

        Gains, guards and the command filter's map are recomputed from ``new`` by the same function as at
        start-up (:meth:`~quad_gpebo_control.kernels.stages.CompiledController.set_gains`); the filter
        keeps its state. A new trajectory shape is built as at start-up; ``estimate_timeout`` is read at
        every step.
        """
        self.controller.set_gains(new)
        if new.trajectory != self.params.trajectory:
            self.controller.trajectory = make_trajectory(new.trajectory)

    # ------------------------------------------------------------ messages -> core
    def _new_step(self, msg, topic: str) -> int | None:
        """The step of an estimate, if it is a new one (:meth:`.sync.EstimatePairing.accept`)."""
        k = self.decode(codec.step, msg, f"a {topic} message")
        return k if k is not None and self.sync.accept(k, topic) else None

    def _on_odometry(self, msg) -> None:
        k = self._new_step(msg, "estimate/odometry")
        if k is None:
            return
        odom = self.decode(codec.ODOMETRY.decode, msg, "an estimate/odometry message")  # (k, y, velocity)
        if odom is not None:
            _, y, velocity = odom
            y[5] = unwrap(y[5], self.sync.yaw)
            odom = (y, velocity)
        if self.sync.odometry(k, odom) is not None:
            self.sync.compute(k)

    def _on_disturbance(self, msg) -> None:
        k = self._new_step(msg, "estimate/disturbance")
        if k is None:
            return
        dist = self.decode(codec.DISTURBANCE.decode, msg, "an estimate/disturbance message")
        if self.sync.disturbance(k, dist if dist is None else dist[1]) is not None:
            self.sync.compute(k)

    def _on_pose(self, msg) -> None:
        try:  # the whole pose, not only its stamp: a bad pose must not move the stale-estimate time base
            k, _ = codec.POSE.decode(msg, self.pns)
        except MessageError:
            return  # the observer counts bad poses
        self.sync.on_pose(k)

    # ------------------------------------------------------------ core -> messages (sync.ControllerIO)
    def law(self, k: int, y, velocity, disturbance):
        fault = self.authority.update(disturbance)
        if fault is not None:
            self.get_logger().error(f"step {k}: {fault}")
        self.counts["implausible_estimates"] = self.authority.count
        return self.controller.update(k / self.rate, y, Estimate(velocity=velocity, disturbance=disturbance))

    def error(self, text: str) -> None:
        if self.warn_throttle():
            self.get_logger().error(text)

    def repeat(self) -> None:
        self.cmd_pub.publish(self.cmd_data)
        if self.ref_data:
            self.ref_pub.publish(self.ref_data)

    def within_limits(self, k: int, omega, out):
        """The speeds to publish: clamped into the rotor limits; saturation and clamping counted and warned."""
        lo, hi = self.limits
        if out is not None:
            beyond = [not lo * lo <= w2 <= hi * hi for w2 in squared_speeds(out.u, self.body)]
            if any(beyond):
                self.counts["saturated_steps"] += 1
                for i, b in enumerate(beyond):
                    self.saturated_per_rotor[i] += b
                self.warn(f"step {k}: demand beyond the rotor limits [{lo:g}, {hi:g}] rad/s on rotor(s) "
                          f"{', '.join(str(i + 1) for i, b in enumerate(beyond) if b)} (saturated steps so far: "
                          f"{self.counts['saturated_steps']})")
        safe = [min(max(float(w), lo), hi) for w in omega]
        if any(a != float(b) for a, b in zip(safe, omega)):
            self.counts["clamped"] += 1
            self.warn(f"step {k}: rotor speeds {[float(w) for w in omega]} outside [{lo:g}, {hi:g}] rad/s: clamped")
        return safe

    def send(self, k: int, omega, out) -> None:
        if self.limits is not None:
            omega = self.within_limits(k, omega, out)
        self.cmd_data = self.rotor_codec.encode(k, self.pns, omega)
        self.cmd_pub.publish(self.cmd_data)  # first: the loop's critical path
        if out is not None:
            self.ref_data = codec.REFERENCE.encode(k, self.pns, out.reference, out.reference_rate)
            self.ref_pub.publish(self.ref_data)
            if self.viz is not None and self.viz.due(k):
                self.viz.add(k, out.reference[0:3], out.reference[3:6])
        else:
            self.ref_data = b""
        if self.wrench_pubs is not None:  # demanded (the law's U) and achieved (the mixer of what was sent)
            achieved = mixer(omega, self.body)
            self.wrench_pubs[0].publish(codec.WRENCH.encode(k, self.pns, achieved if out is None else out.u))
            self.wrench_pubs[1].publish(codec.WRENCH.encode(k, self.pns, achieved))

    # ------------------------------------------------------------ diagnostics, report
    def diagnostics_message(self) -> str:
        if self.authority.tripped:
            return "estimated disturbance beyond the rotors' authority: check the rotor order and spin directions"
        return "stale estimates: hovering" if self.sync.stale else f"last step {self.sync.last_k}"

    def report_fields(self) -> dict:
        return dict(timing=self.extra("timing"), last_step=self.sync.last_k,
                    saturated_per_rotor=list(self.saturated_per_rotor))


def main(args=None) -> int:
    """Entry point ``controller_node``."""
    return ControllerNode.main(args)


__all__ = ["main", "NODE_NAME", "ControllerNode"]

if __name__ == "__main__":
    sys.exit(main())
