"""``plant`` node: the simulated quadcopter (:class:`quad_sim.plant.Plant`) behind ROS topics.

    python -m quad_gpebo_control.ros.plant_node --ros-args --params-file config/paper.yaml -r __ns:=/quad

Publishes (namespace ``/quad`` by default) ``pose``, ``ground_truth/odometry``,
``ground_truth/disturbance`` (true lumped eta_2, gyroscopic terms included),
``/clock`` and ``diagnostics``; subscribes ``rotor_speeds``. Parameters:
:class:`~quad_gpebo_control.params.PlantParams`, plus node-local ones given
with ``-p``: ``trace_path`` (write a ``.npz`` trace at the end, see below),
``wait_for_subscribers`` (pose subscribers to wait for; default 0 = the
observer, plus the controller in ``realtime``, the only mode in which it
subscribes to pose), ``clock_rate`` (``/clock`` messages per second, default
100: every 10th step at 1 kHz, as ``ros2 bag play --clock`` publishes at a
fixed rate; each one costs the sim-time nodes ~75 us of CPU),
``wait_for_recorder`` (lockstep: the recorder is a lockstep participant, see
below; the launcher sets it when it records) and ``executor`` (``events`` |
``single``).

Timing (``timing``)
-------------------
The schedulers and the watchdog are plain classes (:mod:`quad_sim.stepping`).
``lockstep`` (default, deterministic): publish step k (stamp ``t_k = k /
control_rate``), wait for ``rotor_speeds`` stamped ``t_k``, integrate one
period with it, publish step k+1. The run starts once ``pose`` has its
subscribers matched, ``rotor_speeds`` its publisher, and the estimate topics
both ends (graph); if no command arrives for 1 s of wall time the current
pose is published again (the other nodes answer a duplicate stamp with
their cached output). The run ends after ``duration``: the final state
(step N) is published, a summary logged, exit 0.

Lossless recording (``wait_for_recorder``: step k is integrated only once the
recorder's ``recorder/ack`` confirms it wrote step k) and ``realtime`` (a
wall-clock schedule, commands held, the watchdog) are described where they
are implemented: :mod:`quad_sim.stepping`.

In both modes the last line on stdout is ``QUAD_GPEBO_REPORT {json}`` with
the counts, wall time, cycles/s and the pose -> rotor-speed latency (wall
time between publishing pose k and receiving ``rotor_speeds`` k) p50/p99/max.
Stopped by SIGINT / SIGTERM, the plant prints the same report for the steps
run so far (``"stopped_by": "SIGINT"``) after an ``interrupted at step k``
line, and exits 0.

Trace (``trace_path``)
----------------------
For evaluation without a bag: the node also subscribes to ``reference``
(only then) and at the end writes :class:`quad_sim.stepping.Trace`.
"""

from __future__ import annotations

import math
import sys
import time
from types import SimpleNamespace

import numpy as np
from geometry_msgs.msg import AccelStamped, PoseStamped
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from quad_gpebo_control.errors import DivergedError
from quad_gpebo_control.params import PlantParams
from quad_gpebo_control.simulation import build_plant
from quad_sim.disturbances import external_disturbance
from quad_sim.stepping import COUNTS, Lockstep, Realtime, Trace, Watchdog

from . import codec, topics
from .codec import period_ns
from .loop_node import LoopNode
from .node_params import PUBLISHER_DEPTH, REPORT_PREFIX, clock_qos, loop_qos, print_report, publisher_qos, running, \
    spin_for, spin_until, stop_signal
from .viz import plant_views

NODE_NAME = "plant"
RECORDER_ACK = "recorder/ack"  # rosgraph_msgs/Clock: newest step the recorder has written (recorder_node)
RECORDER_FINAL_WAIT = 30.0  # s of wall time the plant waits for the recorder's ack of the final step
RESEND_AFTER = 1.0  # s of wall time without a command before the current pose is sent again
GRAPH_SETTLE = 0.3  # s to let the other nodes' endpoints match each other once the graph is complete


def _percentiles(values) -> dict:
    if not len(values):
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    a = np.asarray(values, dtype=float) * 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


class PlantNode(LoopNode):
    """The plant simulator node (see the module docstring)."""

    NODE_NAME, SCHEMA, COUNTS = NODE_NAME, PlantParams, COUNTS

    def setup(self, p: PlantParams) -> None:
        self.rate = p.control_rate
        self.pns = period_ns(self.rate)
        self.steps = n = int(round(p.duration * self.rate))
        self.lockstep = p.timing == "lockstep"
        self.plant = build_plant(SimpleNamespace(plant=p))
        self.hover = [float(self.plant.body.hover_speed())] * 4
        self.viz = plant_views(self, self.cfg, self.plant)  # live views (ros/viz.py); None when off
        self.pose_data = b""
        self.clock_every = max(1, int(round(self.rate / self.extra("clock_rate"))))
        self.pose_pub = self.create_publisher(PoseStamped, topics.POSE.name, publisher_qos())
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK.name, clock_qos())
        self.gt_odom_pub = self.create_publisher(Odometry, topics.GROUND_TRUTH_ODOMETRY.name, publisher_qos())
        self.gt_dist_pub = self.create_publisher(AccelStamped, topics.GROUND_TRUTH_DISTURBANCE.name, publisher_qos())
        # every command is counted (late, duplicate, rejected...): a deep queue, so that a stalled plant
        # processes a backlog rather than dropping it unseen (the newest command still wins in realtime)
        self.rotor_sub = self.create_subscription(JointState, topics.ROTOR_SPEEDS.name, self._on_command,
                                                  loop_qos(PUBLISHER_DEPTH), raw=True)
        # lockstep + recorder: the recorder's acknowledgements gate the steps (module docstring)
        gate = self.lockstep and self.extra("wait_for_recorder")
        self.ack_sub = (self.create_subscription(Clock, RECORDER_ACK, self._on_ack, loop_qos(), raw=True)
                        if gate else None)
        self.sched = (Lockstep(n, gate, self.counts) if self.lockstep
                      else Realtime(n, 1.0 / self.rate, self.hover, self.counts))
        self.watchdog = Watchdog(self.hover, self.counts)
        self.done = Future()  # completed by the last step (lockstep)
        self.diverged: DivergedError | None = None  # lockstep: raised by the run loop, not in a callback
        self.t_pub = 0.0
        self.last_pub_wall = time.monotonic()
        self.latency: list[float] = []
        self.trace = None
        if self.extra("trace_path"):
            self.trace = Trace(n, self.plant.state, self.plant.lumped_disturbance())
            self.ref_sub = self.create_subscription(MultiDOFJointTrajectory, topics.REFERENCE.name,
                                                    self._on_reference, loop_qos(100), raw=True)

    def apply_params(self, new: PlantParams, changed: set) -> None:
        if any(name.startswith("disturbance.") for name in changed):
            self.plant.disturbance = external_disturbance(new.disturbance)

    # ------------------------------------------------------------ core -> messages
    def _publish_step(self) -> None:
        """Publish step k: pose first (the loop's critical path), then the rest."""
        k, pns, st = self.sched.k, self.pns, self.plant.state
        if not math.isfinite(sum(st)):  # the vehicle diverged: end the run with one line, not a traceback
            raise DivergedError(f"the simulated vehicle diverged at step {k} (t = {k / self.rate:g} s): "
                                "its state is no longer finite")
        self.pose_data = codec.POSE.encode(k, pns, st)
        self.pose_pub.publish(self.pose_data)
        self.t_pub = time.perf_counter()
        if not self.lockstep:
            self.sched.published_at[k] = self.t_pub
        if k % self.clock_every == 0:
            self.clock_pub.publish(codec.CLOCK.encode(k, pns))
        self.gt_odom_pub.publish(codec.ODOMETRY.encode(k, pns, st, st[6:12]))
        eta = self.plant.lumped_disturbance()
        self.gt_dist_pub.publish(codec.DISTURBANCE.encode(k, pns, eta))
        if self.viz is not None and self.viz.due(k):
            self.viz.publish(k, st)
        if k and self.trace is not None:
            self.trace.step(st, eta)
        self.last_pub_wall = time.monotonic()

    def _step(self, omega) -> None:
        if self.trace is not None:
            self.trace.omega.append(omega)
        self.plant.step(omega)
        self.sched.k += 1
        self._publish_step()

    def _republish(self) -> None:
        self.counts["republished"] += 1
        self.pose_pub.publish(self.pose_data)
        self.last_pub_wall = time.monotonic()

    # ------------------------------------------------------------ messages -> core
    def _on_command(self, msg) -> None:
        decoded = self.decode(codec.ROTOR_SPEEDS.decode, msg, "a rotor_speeds message")
        if decoded is None:
            return
        j, omega = decoded
        if self.lockstep:
            accepted, omega = self.sched.on_command(j, omega)
            if accepted:
                self.latency.append(time.perf_counter() - self.t_pub)
            if omega is not None:
                self._advance(omega)
            return
        first = self.sched.on_command(j, omega, time.monotonic())  # realtime: the tick integrates it
        if first is not None:
            self.latency.append(time.perf_counter() - self.sched.published_at[first])

    def _advance(self, omega) -> None:
        """Lockstep: integrate step k with its command, publish step k+1.

        Runs in a subscription callback: a diverged vehicle is kept for the run loop to raise
        (raised here, the executor would log it as a FATAL callback exception with a traceback).
        """
        try:
            self._step(omega)
        except DivergedError as err:
            self.diverged = err
            self.sched.finished = True
            self.done.set_result(False)
            return
        if self.sched.k >= self.steps:
            self.sched.finished = True
            self.done.set_result(True)

    def _on_ack(self, msg) -> None:
        j = self.decode(codec.step, msg, f"a {RECORDER_ACK} message")
        omega = self.sched.on_ack(j) if j is not None else None
        if omega is not None:
            self._advance(omega)

    def _recorder_gone(self) -> bool:
        """The gating recorder is no longer there: stop waiting for it (counted, warned once)."""
        if self.ack_sub is None or self.ack_sub.get_publisher_count() > 0:
            return False
        self.get_logger().warning(f"the recorder's {RECORDER_ACK} publisher is gone at step {self.sched.k}: "
                                  "no longer waiting for it")
        self.ack_sub = None
        omega = self.sched.recorder_lost()
        if omega is not None:
            self._advance(omega)
        return True

    def _on_reference(self, msg) -> None:
        decoded = self.decode(codec.REFERENCE.decode, msg, "a reference message")
        if decoded is not None:
            self.trace.add_reference(decoded[0], decoded[1])

    # ------------------------------------------------------------ run
    def _graph_ready(self) -> bool:
        wanted = self.extra("wait_for_subscribers") or (1 if self.lockstep else 2)
        count_subs, count_pubs = self.count_subscribers, self.count_publishers
        return (self.pose_pub.get_subscription_count() >= wanted
                and self.rotor_sub.get_publisher_count() >= 1
                and (self.ack_sub is None or self.ack_sub.get_publisher_count() >= 1)
                and count_subs(topics.ROTOR_SPEEDS.name) >= 2
                and count_pubs(topics.ESTIMATE_ODOMETRY.name) >= 1 and count_subs(topics.ESTIMATE_ODOMETRY.name) >= 1
                and count_pubs(topics.ESTIMATE_DISTURBANCE.name) >= 1
                and count_subs(topics.ESTIMATE_DISTURBANCE.name) >= 1)

    def run(self) -> int:
        executor = self.start_executor()
        log = self.get_logger()
        log.info(f"{self.params.timing}: {self.steps} steps at {self.rate:g} Hz; waiting for the "
                 f"observer and controller")
        next_note = time.monotonic() + 5.0
        while not spin_until(executor, self._graph_ready, 0.05, next_note):
            if not running():
                return self._interrupted()
            log.info("still waiting for pose subscribers / rotor_speeds publisher ...")
            next_note = time.monotonic() + 5.0
        spin_until(executor, lambda: False, 0.05, time.monotonic() + GRAPH_SETTLE)
        log.info("all topics matched: starting")
        self.wall_start = time.monotonic()
        self.cpu_start = time.process_time()
        if self.lockstep:
            self._run_lockstep(executor)
        else:
            self._run_realtime(executor)
        self.wall = time.monotonic() - self.wall_start
        if not running():
            return self._interrupted()
        self._finish(executor)
        return 0

    def _interrupted(self) -> int:
        """SIGINT / SIGTERM: the partial report (steps so far), no ROS traffic; exit 0."""
        if not hasattr(self, "wall"):
            self.wall = time.monotonic() - self.wall_start if hasattr(self, "wall_start") else 0.0
        if not hasattr(self, "cpu_start"):
            self.cpu_start = time.process_time()
        k, c = self.sched.k, self.counts
        if not self.lockstep:
            c["missing"] = self.sched.missing(k)
        c["steps"] = k
        rep = self.report()
        print(f"[INFO] [plant]: {stop_signal() or 'shutdown'}: interrupted at step {k} of {self.steps} "
              f"({k / self.rate:g} s of {self.steps / self.rate:g} s simulated, {self.wall:.2f} s wall); "
              f"watchdog ticks {c['watchdog_ticks']}, missed deadlines {c['missed_deadlines']}, "
              f"late {c['late']}, missing {c['missing']}, rejected {c['rejected']}",
              file=sys.stderr, flush=True)
        print_report(rep)
        return 0

    def _run_lockstep(self, executor) -> None:
        self._publish_step()
        lock = self.sched
        while running() and not lock.finished:
            spin_for(executor, 0.1, self.done)
            if lock.held is not None:  # waiting for the recorder, not for a lost command
                self._recorder_gone()
            elif time.monotonic() - self.last_pub_wall > RESEND_AFTER and not lock.finished:
                self.warn(f"no rotor_speeds for step {lock.k} after {RESEND_AFTER:g} s: publishing its pose again")
                self._republish()
            self.refresh_diagnostics()
        if self.diverged is not None:
            raise self.diverged

    def _run_realtime(self, executor) -> None:
        # arming: step 0 is a lockstep handshake, so every connection has carried one message (the
        # first one over a new connection can take tens of ms) before the wall-clock schedule starts
        self._publish_step()
        rt = self.sched
        while running() and rt.cmd_k < 0:
            executor.spin_once(timeout_sec=0.1)
            if time.monotonic() - self.last_pub_wall > RESEND_AFTER:
                self._republish()
        start = self.wall_start = rt.cmd_wall = time.monotonic()
        self.cpu_start = time.process_time()
        while running() and rt.k < self.steps:
            deadline = rt.deadline(start)
            now = time.monotonic()
            while now < deadline:
                spin_for(executor, deadline - now)
                now = time.monotonic()
            wd = self.params.watchdog
            omega, event = self.watchdog.select(rt.tick(now - deadline), now - rt.cmd_wall, wd.timeout, wd.action)
            if event == "tripped":
                self.get_logger().warning(f"watchdog: no fresh command for {wd.timeout:g} s at step {rt.k}: "
                                          f"{wd.action}")
            elif event == "recovered":
                self.get_logger().info(f"watchdog: commands are back at step {rt.k}")
            self._step(omega)
            self.refresh_diagnostics()
        self.counts["missing"] = rt.missing(self.steps)

    def refresh_diagnostics(self) -> None:
        self.counts["steps"] = self.sched.k
        super().refresh_diagnostics()

    def diagnostics_warn(self) -> bool:
        return bool(self.counts["rejected"] or self.counts["missed_deadlines"] or self.counts["watchdog_ticks"])

    def report(self) -> dict:
        steps = self.sched.k
        rep = dict(node=NODE_NAME, timing=self.params.timing, rate=self.rate, steps=steps,
                   wall_s=self.wall, cpu_s=time.process_time() - self.cpu_start,
                   cycles_per_s=steps / self.wall if self.wall > 0 else math.nan,
                   latency_ms=_percentiles(self.latency), counts=dict(self.counts),
                   rejected_by_reason=dict(self.rejected_by_reason), published=dict(self.published))
        if not self.lockstep:
            rep["lateness_ms"] = _percentiles([max(v, 0.0) for v in self.sched.lateness])
        return rep

    def _finish(self, executor) -> None:
        # let the final messages (and the last reference) reach their readers
        if self.trace is not None:
            spin_until(executor, self.trace.complete, 0.05, time.monotonic() + 1.0)
        if self.lockstep and self.sched.gate_recorder:  # the recorder's ack of the final step (its command too)
            spin_until(executor, lambda: self.sched.acked >= self.steps or self._recorder_gone(), 0.05,
                       time.monotonic() + RECORDER_FINAL_WAIT)
        for pub in (self.pose_pub, self.gt_odom_pub, self.gt_dist_pub):
            pub.wait_for_all_acked(Duration(nanoseconds=int(0.5 * 1e9)))
        c = self.counts
        c["steps"] = self.sched.k
        rep = self.report()
        self.diag.counters = dict(c)
        self.diag.message = "finished"
        self.diag.publish()
        if self.trace is not None:
            self.trace.write(self.extra("trace_path"), self.rate, self.latency if self.lockstep else ())
        lat = rep["latency_ms"]
        extra = f"; watchdog ticks {c['watchdog_ticks']}"
        if not self.lockstep:
            extra += (f", missed deadlines {c['missed_deadlines']}, late {c['late']}, missing "
                      f"{c['missing']}, stale ticks {c['stale_ticks']}")
        elif self.extra("wait_for_recorder"):
            extra += f", steps held for the recorder {c['recorder_waits']}"
        self.get_logger().info(
            f"done: {rep['steps']} steps in {rep['wall_s']:.2f} s wall, {rep['cycles_per_s']:.0f} cycles/s; "
            f"pose->rotor_speeds latency p50 {lat['p50']:.3f} ms, p99 {lat['p99']:.3f} ms{extra}")
        print_report(rep)


def main(args=None) -> int:
    """Entry point ``plant_node``."""
    return PlantNode.main(args)


__all__ = ["main", "NODE_NAME", "REPORT_PREFIX", "PlantNode"]

if __name__ == "__main__":
    sys.exit(main())
