"""``plant`` node: the simulated quadcopter (:class:`quad_sim.plant.Plant`) behind ROS topics.

    python -m quad_sim.ros.plant_node --ros-args --params-file config/paper.yaml -r __ns:=/quad

Publishes the pose y_k (just before it ``rotor_speeds/measured``: the rotors' own speeds at t_k, the motors'
state of :class:`~quad_sim.plant.Plant` or RotorPy's), takes the rotor speeds stamped t_k and holds them over
[t_k, t_{k+1}] (RK4); also publishes ``ground_truth/odometry``, ``ground_truth/disturbance`` (the true lumped eta_2),
``/clock`` and ``diagnostics`` (README, Topic contract). Parameters:
:class:`~quad_gpebo_control.params.PlantParams` plus the node-local ones. It starts once the loop's
topics are matched (``_graph_ready``); the run itself -- lockstep or real time, watchdog, recorder
acks, trace, report -- is :class:`quad_sim.plant_loop.PlantLoop`.
"""

from __future__ import annotations

import sys
from types import SimpleNamespace

from geometry_msgs.msg import AccelStamped, PoseStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from quad_gpebo_control.params import PlantParams
from quad_sim.offline.simulation import build_plant
from quad_sim.disturbances import external_disturbance
from quad_sim.plant_loop import PlantLoop
from quad_sim.stepping import COUNTS

from quad_gpebo_control.ros import codec, topics
from quad_gpebo_control.ros.codec import period_ns
from quad_gpebo_control.ros.gate import AckGate
from quad_gpebo_control.ros.lifecycle import REPORT_PREFIX, print_report
from quad_gpebo_control.ros.loop_node import LoopNode
from quad_gpebo_control.ros.qos import PUBLISHER_DEPTH, clock_qos, loop_qos, publisher_qos
from quad_gpebo_control.ros.spin import Spinner, running, stop_signal, tight_timer_slack
from quad_gpebo_control.ros.viz import plant_views

NODE_NAME = "plant"
RECORDER_ACK = "recorder/ack"  # rosgraph_msgs/Clock: newest step the recorder has written (recorder_node)


class PlantNode(LoopNode):
    """The plant simulator node (see the module docstring); the I/O of its :class:`PlantLoop`."""

    NODE_NAME, SCHEMA, COUNTS = NODE_NAME, PlantParams, COUNTS
    OWNED_INPUTS = (topics.ROTOR_SPEEDS.name,)
    WARN_COUNTS = ("rejected", "missed_deadlines", "watchdog_ticks")

    def setup(self, p: PlantParams) -> None:
        self.rotor_codec = codec.rotor_speeds_codec(p.rotors.order)  # the topic's rotor numbering
        self.rate, self.pns = p.control_rate, period_ns(p.control_rate)
        self.lockstep = self.extra("timing") == "lockstep"
        plant = build_plant(SimpleNamespace(plant=p))
        plant.warm()  # its kernels (or RotorPy's first step) now, not in the first ticks of the run
        self.viz = plant_views(self, self.cfg, plant)  # live views (ros/viz.py); None when off
        self.pose_data, self.measured_data = b"", b""
        self.clock_every = max(1, int(round(self.rate / self.extra("clock_rate"))))
        self.measured_pub = self.create_publisher(JointState, topics.ROTOR_SPEEDS_MEASURED.name, publisher_qos())
        self.pose_pub = self.create_publisher(PoseStamped, topics.POSE.name, publisher_qos())
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK.name, clock_qos())
        self.gt_odom_pub = self.create_publisher(Odometry, topics.GROUND_TRUTH_ODOMETRY.name, publisher_qos())
        self.gt_dist_pub = self.create_publisher(AccelStamped, topics.GROUND_TRUTH_DISTURBANCE.name, publisher_qos())
        # every command is counted (late, duplicate, rejected...): a deep queue, so that a stalled plant
        # processes a backlog rather than dropping it unseen (the newest command still wins in realtime)
        self.rotor_sub = self.subscribe_input(JointState, topics.ROTOR_SPEEDS.name, self._on_command,
                                              PUBLISHER_DEPTH)
        gate = self.lockstep and self.extra("wait_for_recorder")  # the recorder's acks gate the steps
        self.ack_sub = (self.create_subscription(Clock, RECORDER_ACK, self._on_ack, loop_qos(), raw=True)
                        if gate else None)
        self.ack_gate = AckGate(lambda: self.ack_sub.get_publisher_count()) if gate else None
        steps, trace = int(round(p.duration * self.rate)), bool(self.extra("trace_path"))
        if trace:
            self.ref_sub = self.create_subscription(MultiDOFJointTrajectory, topics.REFERENCE.name,
                                                    self._on_reference, loop_qos(100), raw=True)
        self.loop = PlantLoop(plant, self.rate, steps, self.lockstep, self.ack_gate, lambda: self.params.watchdog,
                              self.counts, self, self.get_logger(), trace, self.extra("resend_after"))

    def apply_params(self, new: PlantParams, changed: set) -> None:
        """Apply an accepted change of writable parameters (the read-only ones rclpy refuses): a new
        disturbance profile is built as at start-up; the watchdog's parameters are read at every tick."""
        if new.disturbance != self.params.disturbance:
            self.loop.plant.disturbance = external_disturbance(new.disturbance)

    # ------------------------------------------------------------ core -> messages (PlantIO)
    def publish_pose(self, k: int, st) -> None:
        # the rotors' speeds first: an observer that is fed them has them when pose k arrives
        self.measured_data = self.rotor_codec.encode(k, self.pns, self.loop.plant.rotor_speeds)
        self.measured_pub.publish(self.measured_data)
        self.pose_data = codec.POSE.encode(k, self.pns, st)
        self.pose_pub.publish(self.pose_data)

    def publish_rest(self, k: int, st, eta) -> None:
        pns = self.pns
        if k % self.clock_every == 0:  # /clock at a fixed rate, as ``ros2 bag play --clock`` (~75 us each for a reader)
            self.clock_pub.publish(codec.CLOCK.encode(k, pns))
        self.gt_odom_pub.publish(codec.ODOMETRY.encode(k, pns, st, st[6:12]))
        self.gt_dist_pub.publish(codec.DISTURBANCE.encode(k, pns, eta))
        if self.viz is not None and self.viz.due(k):
            self.viz.publish(k, st)

    def republish(self) -> None:
        self.measured_pub.publish(self.measured_data)
        self.pose_pub.publish(self.pose_data)

    # ------------------------------------------------------------ messages -> core
    def _on_command(self, msg) -> None:
        decoded = self.decode(self.rotor_codec.decode, msg, "a rotor_speeds message")
        if decoded is not None:
            self.loop.on_command(*decoded)

    def _on_ack(self, msg) -> None:
        j = self.decode(codec.step, msg, f"a {RECORDER_ACK} message")
        if j is not None:
            self.ack_gate.on_ack(j)
            self.loop.on_release()

    def _on_reference(self, msg) -> None:
        decoded = self.decode(codec.REFERENCE.decode, msg, "a reference message")
        if decoded is not None:
            self.loop.trace.add_reference(decoded[0], decoded[1])

    # ------------------------------------------------------------ run
    def _graph_ready(self) -> bool:
        fused = self._fused()
        wanted = self.extra("wait_for_subscribers") or (1 if self.lockstep or fused else 2)
        subs, pubs = self.count_subscribers, self.count_publishers
        if not (self.pose_pub.get_subscription_count() >= wanted and self.rotor_sub.get_publisher_count() >= 1
                and (self.ack_sub is None or self.ack_sub.get_publisher_count() >= 1)):
            return False
        if fused:  # one process observes and controls: nobody else needs the estimates
            return True
        return (subs(topics.ROTOR_SPEEDS.name) >= 2
                and pubs(topics.ESTIMATE_ODOMETRY.name) >= 1 and subs(topics.ESTIMATE_ODOMETRY.name) >= 1
                and pubs(topics.ESTIMATE_DISTURBANCE.name) >= 1 and subs(topics.ESTIMATE_DISTURBANCE.name) >= 1)

    def _fused(self) -> bool:
        """The commands come from the process that also publishes the estimates (estimator_controller_node):
        a writer of ``rotor_speeds`` and one of ``estimate/odometry`` share a DDS participant (GUID prefix)."""
        def participants(topic: str) -> set[bytes]:
            infos = self.get_publishers_info_by_topic(self.resolve_topic_name(topic))
            return {bytes(i.endpoint_gid[:12]) for i in infos}
        return bool(participants(topics.ROTOR_SPEEDS.name) & participants(topics.ESTIMATE_ODOMETRY.name))

    def run(self) -> int:
        loop = self.loop
        loop.spinner = Spinner(self.start_executor())
        if not self.lockstep:
            tight_timer_slack()  # the ticks' waits end at their deadline, not up to 50 us later
        if loop.wait_for_graph(self._graph_ready):
            loop.run()
        if not running():
            return self._interrupted()
        loop.finish()
        for pub in (self.pose_pub, self.gt_odom_pub, self.gt_dist_pub):
            pub.wait_for_all_acked(Duration(nanoseconds=int(0.5 * 1e9)))
        rep = self.report()
        self.diag.counters, self.diag.message = dict(self.counts), "finished"
        self.diag.publish()
        self.get_logger().info(loop.end(rep, self.extra("trace_path")))
        print_report(rep)
        return 0

    def _interrupted(self) -> int:
        """SIGINT / SIGTERM: the partial report (steps so far), no ROS traffic; exit 0."""
        self.loop.stopped()
        rep, line = self.report(), self.loop.interrupted_line(stop_signal() or "shutdown")
        print(f"[INFO] [plant]: {line}", file=sys.stderr, flush=True)
        print_report(rep)
        return 0

    def report(self) -> dict:
        return self.loop.report(rejected_by_reason=dict(self.rejected_by_reason), published=dict(self.published))


def main(args=None) -> int:
    """Entry point ``plant_node``."""
    return PlantNode.main(args)


__all__ = ["main", "NODE_NAME", "REPORT_PREFIX", "PlantNode"]

if __name__ == "__main__":
    sys.exit(main())
