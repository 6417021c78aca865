"""Faults injected into running node loops (real processes, loopback DDS, one ROS domain per test).

* Bad messages (lockstep and real time): a probe publisher injects NaN / inf rotor speeds, wrong,
  repeated and missing rotor names, wrong array lengths, truncated CDR, duplicate stamps (an echo
  of the controller's command) and stale stamps on ``rotor_speeds``, and NaN poses (at the current
  step, or stamped far ahead) on ``pose``. Must happen: the plant (its report) and the observer
  (``diagnostics``) count each kind under its reason, the run finishes all its steps, the
  controller answers the poses. Must not happen: a non-finite or malformed command from the
  controller (every ``rotor_speeds`` message it publishes is checked), or one for a future step.
* Controller SIGKILLed in a real-time run: the plant's watchdog holds the last command for
  ``watchdog.timeout``, then applies ``watchdog.action`` (the paper config's ``hover``) until the
  end (report, log and trace). Launched, the same crash ends the launch non-zero naming ``controller``.
* Observer SIGKILLed and restarted in a real-time run: the controller falls back to the hover
  speed on all rotors while estimates are stale, and resumes the control law when they return.
* A loop node SIGKILLed during a recording launch: the bag is readable with rosbags (the
  launcher stops the recorder last, so it closes its bag).

Nodes that must outlive a crashed sibling are started directly: :func:`launch` stops the others
(SIGINT) within its 50 ms poll of a death, before a 0.1 s watchdog can act, and a plant stopped by
SIGINT prints no report.

Seen on 2 cores after a SIGKILL (Fast DDS 2.14, not our code; not after a clean stop): the new
observer of a restart gets its first pose 1-6 s after it is up; once it is back, the controller's
commands stop for ~0.34 s in about 2 of 3 runs, and the plant's watchdog acts; a plant whose
controller was just killed may stall for ~0.1 s. The tests allow for all three.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np
import pytest
import yaml

from helpers.realtime import RT_HOVER
from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.params import load_scenario
from quad_gpebo_control.ros import cdr, codec, shm
from quad_sim.launch import NODE_MODULES, REPORT_PREFIX, launch
from quad_gpebo_control.ros.topics import ROTOR_NAMES
from quad_gpebo_control.model import RigidBody

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"
SCENARIO = load_scenario(CONFIG)
HOVER = float(RigidBody.from_params(SCENARIO.plant.model).hover_speed())
INJECTOR_FRAME = "fault_injector"  # header.frame_id of every injected rotor_speeds message
RT_RATE = 500.0  # real-time runs: 2 ms periods leave headroom on 2 cores
# Real-time runs start the command filter from the first command (the code default, meant for real vehicles),
# not from the measured attitude as the paper's config does: that asks ~1,400 N m in the first millisecond
# (docs/fidelity.md), and on a loaded machine, where commands come late and are held, such a transient took
# the state out of the float range within a second (seen at load 8-17: diverged at t = 0.48, 1.24 and
# 1.45 s), failing tests of rejection and watchdogs, which are not about the law. Lockstep keeps the paper's.
RT_FILTER = {"command_filter.start": "command"}  # the controller's


# ----------------------------------------------------------------------------- processes

def _children(module: str) -> list[int]:
    """PIDs of this process's children running ``python -m module`` (the launcher's nodes)."""
    me, out = os.getpid(), []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                argv = f.read().decode(errors="replace").split("\0")
        except (OSError, ValueError, IndexError):
            continue
        if ppid == me and module in argv:
            out.append(int(entry))
    return out


class _Lines:
    """A ``stream`` for :func:`launch` (or a pipe reader): keeps lines, wakes waiters."""

    def __init__(self):
        self.lines: list[str] = []
        self.cond = threading.Condition()
        self._part = ""

    def write(self, text: str) -> None:
        with self.cond:
            self._part += text
            *done, self._part = self._part.split("\n")
            self.lines.extend(done)
            self.cond.notify_all()

    def flush(self) -> None:
        pass

    def wait_for(self, text: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                for line in self.lines:
                    if text in line:
                        return line
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no line with {text!r} within {timeout:g} s:\n" + "\n".join(self.lines[-30:]))
                self.cond.wait(left)

    def text(self) -> str:
        with self.cond:
            return "\n".join(self.lines + [self._part])


class _Node:
    """One node as a direct child process (stdout + stderr merged into ``out``)."""

    def __init__(self, name: str, ros_env, overrides: Path, *params: str):
        argv = [sys.executable, "-m", NODE_MODULES[name], "--ros-args", "--params-file", str(CONFIG),
                "--params-file", str(overrides), "-r", "__ns:=/quad"]
        for p in params:
            argv += ["-p", p]
        self.name, self.ros_env = name, ros_env
        self.out = _Lines()
        self.proc = subprocess.Popen(argv, env=ros_env.env, cwd=REPO, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, bufsize=1, start_new_session=True)
        self.thread = threading.Thread(target=self._pump, daemon=True)
        self.thread.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            self.out.write(line)

    def kill(self) -> None:
        """SIGKILL, then remove the shared-memory segments it owned (a killed process cannot)."""
        owned = shm.owned_segments(self.proc.pid)
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)
        shm.remove_orphaned(owned)
        self.ros_env.killed.update(owned)  # and again at the end (the ports the other nodes re-create)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT, then SIGKILL if it does not exit within ``timeout``; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.thread.join(5)
        return self.proc.returncode

    def report(self) -> dict | None:
        import json

        for line in self.out.text().splitlines():
            if line.startswith(REPORT_PREFIX):
                return json.loads(line[len(REPORT_PREFIX):])
        return None


def _realtime_overrides(tmp_path: Path, duration: float, estimate_timeout: float | None = None) -> Path:
    """Per-node sections after the config (as the launcher writes them): real time at RT_RATE."""
    doc = {f"/quad/{node}": {"ros__parameters": {"control_rate": RT_RATE}} for node in NODE_MODULES}
    doc["/quad/plant"]["ros__parameters"].update(timing="realtime", duration=float(duration))
    doc["/quad/controller"]["ros__parameters"]["command_filter"] = {"start": RT_FILTER["command_filter.start"]}
    if estimate_timeout is not None:
        doc["/quad/controller"]["ros__parameters"]["estimate_timeout"] = float(estimate_timeout)
    path = tmp_path / "overrides.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _stop_all(nodes) -> None:
    for node in nodes:
        node.stop()


# ----------------------------------------------------------------------------- the probe

class _Probe:
    """An rclpy node in this process (own context, the test's domain).

    Records every ``rotor_speeds`` message (raw CDR) and the nodes' ``diagnostics``; optionally
    injects faults from a 5 ms timer, so the injections are built from the controller's newest
    command (its step is the loop's current one) at the time they go out. An EventsExecutor keeps
    up with a lockstep loop (a SingleThreadedExecutor here fell 1000 messages behind).
    """

    def __init__(self, domain_id: int, *, inject: bool = False, rate: float = RT_RATE, gate_pose: int = 0,
                 ack: bool = False):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from rclpy.experimental import EventsExecutor
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState

        from quad_gpebo_control.ros.qos import loop_qos

        self.rclpy = rclpy
        self.JointState, self.PoseStamped = JointState, PoseStamped
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("fault_probe", namespace="/quad", context=self.context)
        self.lock = threading.Lock()
        self.commands: list[tuple] = []  # (frame, k, names, velocity) of every rotor_speeds message
        self.undecodable = 0  # rotor_speeds messages that do not decode (only our truncated injections may)
        self.diagnostics: dict[str, dict[str, str]] = {}  # status name -> newest counters
        self.k = -1  # step of the newest controller command
        self.period = codec.period_ns(rate)
        qos = loop_qos(1000)
        self.qos = qos
        self.rotor_sub = self.node.create_subscription(JointState, "rotor_speeds", self._on_rotor, qos, raw=True)
        self.node.create_subscription(DiagnosticArray, "diagnostics", self._on_diagnostics, qos)
        self.schedule: deque = deque()
        self.sent: dict[str, int] = {}
        self.inject = inject
        self.injecting = False
        self.handshake_sent = False  # see _inject
        self.pose_sub = None
        self.gate_pose = gate_pose
        if inject:
            # as deep as the nodes' own publishers: a keep-last writer drops its oldest unacknowledged sample
            # when full, so a reader stalled for longer than depth x 5 ms (the injection period) under load
            # would lose injections (seen with depth 10: the observer counted 7-8 of 12 per kind)
            self.rotor_pub = self.node.create_publisher(JointState, "rotor_speeds", loop_qos(1000))
            self.pose_pub = self.node.create_publisher(PoseStamped, "pose", loop_qos(1000))
            self.node.create_timer(0.005, self._inject)
        if gate_pose:
            self.gate_timer = self.node.create_timer(0.02, self._gate)
        # lockstep: the probe stands in for the recorder (plant wait_for_recorder): it acknowledges step k when
        # it hears the controller's command k, and holds the loop at ``ack_limit`` until every injection has
        # been acknowledged by its readers, so the run cannot end with injections still in flight
        self.ack_pub = None
        self.ack_limit: int | None = None
        self.acked = -1
        if ack:
            from rosgraph_msgs.msg import Clock

            self.ack_msg = Clock()
            self.ack_pub = self.node.create_publisher(Clock, "recorder/ack", loop_qos(1000))
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop_flag = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stop_flag.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def drain(self, quiet: float = 0.5, timeout: float = 15.0) -> None:
        """Wait until no rotor_speeds message arrived for ``quiet`` s (the probe may lag behind)."""
        deadline = time.monotonic() + timeout
        last, since = -1, time.monotonic()
        while time.monotonic() < deadline:
            with self.lock:
                n = len(self.commands)
            now = time.monotonic()
            if n != last:
                last, since = n, now
            elif now - since >= quiet:
                return
            time.sleep(0.05)

    def wait_for_step(self, k: int, timeout: float) -> None:
        """Wait until a controller command of step >= ``k`` has arrived (the loop is at step k)."""
        deadline = time.monotonic() + timeout
        while self.k < k:
            assert time.monotonic() < deadline, f"no command of step {k} within {timeout:g} s (newest {self.k})"
            time.sleep(0.01)

    def close(self) -> None:
        self.stop_flag.set()
        self.thread.join(5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)

    # --- matching
    def _matched(self, endpoint, topic: str, at_least: int) -> bool:
        """``endpoint`` is matched with every endpoint of the other side the graph shows, >= ``at_least``."""
        if hasattr(endpoint, "get_subscription_count"):
            matched, known = endpoint.get_subscription_count(), self.node.count_subscribers(topic)
        else:
            matched, known = endpoint.get_publisher_count(), self.node.count_publishers(topic)
        return known >= at_least and matched >= known

    def _gate(self) -> None:
        """Subscribe to pose (which the plant waits for) once the controller's commands reach the probe.

        Without this, the plant may start the run before the probe is matched with the controller
        (seen: up to 1.7 s late on 2 loaded cores), and the first commands would go unchecked.
        """
        if not self._matched(self.rotor_sub, "rotor_speeds", 2 if self.inject else 1):
            return
        self.gate_timer.cancel()
        self.pose_sub = self.node.create_subscription(self.PoseStamped, "pose", lambda _data: None, self.qos,
                                                      raw=True)

    # --- recording
    def _on_rotor(self, data: bytes) -> None:
        try:
            fields = cdr.decode(codec.ROTOR_SPEEDS.layout, data)
        except MessageError:  # counted: the test compares the count with the truncated messages it injected
            with self.lock:
                self.undecodable += 1
            return
        sec, nanosec = fields["header.stamp"]
        frame, names, velocity = fields["header.frame_id"], fields["name"], fields["velocity"]
        t = sec * 1_000_000_000 + nanosec
        with self.lock:
            self.commands.append((frame, t, names, velocity))
        if frame != INJECTOR_FRAME:
            self.k = max(self.k, t // self.period)
            self._ack()

    def _ack(self) -> None:
        """Acknowledge the newest command's step, up to ``ack_limit``."""
        k = self.k if self.ack_limit is None else min(self.k, self.ack_limit)
        if self.ack_pub is not None and k > self.acked:
            self.acked = k
            self.ack_msg.clock.sec, self.ack_msg.clock.nanosec = divmod(k * self.period, 1_000_000_000)
            self.ack_pub.publish(self.ack_msg)

    def _on_diagnostics(self, msg) -> None:
        with self.lock:
            for status in msg.status:
                self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}

    def controller_commands(self) -> list[tuple]:
        """``(stamp_ns, names, velocity)`` of every rotor_speeds message the probe did not inject."""
        with self.lock:
            return [(t, names, v) for frame, t, names, v in self.commands if frame != INJECTOR_FRAME]

    def counter(self, node: str, key: str) -> int:
        with self.lock:
            return int(float(self.diagnostics.get(f"/quad/{node}", {}).get(key, 0)))

    # --- injection
    def _joint_state(self, k: int, names, velocity):
        msg = self.JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * self.period, 1_000_000_000)
        msg.header.frame_id = INJECTOR_FRAME
        msg.name = list(names)
        msg.velocity = [float(v) for v in velocity]
        return msg

    def inject_all(self, kinds, hold_within: int) -> None:
        """Schedule ``kinds``; with ``ack``, the loop waits at most ``hold_within`` steps ahead for them."""
        if self.ack_pub is not None:
            self.ack_limit = self.k + hold_within
        self.schedule.extend(kinds)

    def _release(self) -> None:
        """Every injection has reached every reader (acknowledged): let the loop go on."""
        from rclpy.duration import Duration

        if (self.ack_limit is not None and not self.schedule and self.rotor_pub.wait_for_all_acked(Duration(seconds=0))
                and self.pose_pub.wait_for_all_acked(Duration(seconds=0))):
            self.ack_limit = None
            self._ack()

    def _inject(self) -> None:
        if not self.schedule or self.k < 0:
            self._release()
            return
        if not self.injecting:  # injected messages must reach every reader: a late match would lose them
            # rotor_speeds: the plant, the observer and the probe; pose: the observer, the probe,
            # (the controller in real time)
            if not self.handshake_sent:
                if not (self._matched(self.rotor_pub, "rotor_speeds", 3)
                        and self._matched(self.pose_pub, "pose", self.gate_pose)):
                    return
                # our writers see the readers, but a reader that has not matched our writer yet drops what
                # it gets (seen: the observer counted 23 of 24 NaN messages). A reader acknowledges a
                # reliable sample only once it has matched the writer: send one harmless, counted message
                # per topic (a command and a pose of step 0, long past) and inject once all are acknowledged
                self.rotor_pub.publish(self._joint_state(0, ROTOR_NAMES, [HOVER] * 4))
                pose = self.PoseStamped()
                pose.header.frame_id = "world"
                pose.pose.orientation.w = 1.0
                self.pose_pub.publish(pose)
                self.handshake_sent = True
            from rclpy.duration import Duration

            if not (self.rotor_pub.wait_for_all_acked(Duration(seconds=0))
                    and self.pose_pub.wait_for_all_acked(Duration(seconds=0))):
                return
            self.injecting = True
        kind = self.schedule[0]
        k, w = self.k, [HOVER] * 4
        i = self.sent.get(kind, 0)
        rotor = ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
        if kind == "non_finite_speeds":
            bad = [math.nan, math.inf, -math.inf][i % 3]
            msg = self._joint_state(k, rotor, [w[0], bad, w[2], w[3]])
        elif kind == "bad_names":
            names = [["rotor_1", "rotor_2", "rotor_3", "rotor_5"], ["rotor_1", "rotor_1", "rotor_3", "rotor_4"],
                     ["front", "rear", "left", "right"]][i % 3]
            msg = self._joint_state(k, names, w)
        elif kind == "bad_length":  # 3 or 5 speeds, or names missing (none, or 3 of 4)
            names, velocity = [(rotor, w[:3]), (rotor, w + [HOVER]), ([], w), (rotor[:3], w)][i % 4]
            msg = self._joint_state(k, names, velocity)
        elif kind == "truncated":
            from rclpy.serialization import serialize_message

            msg = serialize_message(self._joint_state(k, rotor, w))[:20 + i % 40]
        elif kind == "duplicate_stamp":  # the controller's newest command again, byte-equal values
            own = self.controller_commands()
            if not own:
                return
            t, names, velocity = own[-1]
            msg = self._joint_state(t // self.period, names, velocity)
        elif kind == "stale_stamp":  # a valid command for a step long gone
            msg = self._joint_state(max(0, k - 200), rotor, [0.0] * 4)
        elif kind == "nan_pose":  # the current step, or one far ahead (must not move any time base)
            msg = self.PoseStamped()
            ahead = 5000 if i % 3 == 2 else 0
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod((k + ahead) * self.period, 1_000_000_000)
            msg.header.frame_id = "world"
            msg.pose.orientation.w = 1.0
            (msg.pose.position if i % 2 else msg.pose.orientation).x = math.nan
            self.pose_pub.publish(msg)
            self._sent(kind)
            return
        else:
            raise AssertionError(kind)
        self.rotor_pub.publish(msg)
        self._sent(kind)

    def _sent(self, kind: str) -> None:
        self.schedule.popleft()
        self.sent[kind] = self.sent.get(kind, 0) + 1


def _warnings(lines) -> str:
    """The WARN / ERROR lines of a run's output (for assertion messages)."""
    return "\n".join(line for line in lines if "WARN" in line or "ERROR" in line or "error" in line)[-4000:]


def _assert_commands_finite(commands, minimum: int) -> None:
    assert len(commands) >= minimum, f"only {len(commands)} controller commands"
    for t, names, velocity in commands:
        assert list(names) == list(ROTOR_NAMES) and len(velocity) == 4, (t, names, velocity)
        assert all(math.isfinite(v) for v in velocity), f"non-finite command at {t} ns: {velocity}"


# ----------------------------------------------------------------------------- bad messages

KINDS = ("non_finite_speeds", "bad_names", "bad_length", "truncated", "duplicate_stamp", "stale_stamp", "nan_pose")
PER_KIND = 12
HOLD_WITHIN = 1000  # lockstep: steps the loop may run ahead of the injection's start (of 5000)
OBSERVER_EXPECTED = {"non_finite": 2 * PER_KIND, "bad_names": PER_KIND, "bad_length": PER_KIND,
                     "malformed": PER_KIND}


@pytest.mark.parametrize("timing", ["lockstep", "realtime"])
def test_bad_messages_are_counted_and_never_reach_the_commands(ros_env, timing):
    """Injects every kind of bad message PER_KIND times into a running loop (see the module docstring)."""
    realtime = timing == "realtime"
    duration = 5.0
    rate = RT_RATE if realtime else SCENARIO.plant.control_rate
    # the plant waits for the probe's pose subscription (opened once the probe hears the controller)
    pose_readers = 3 if realtime else 2  # + the observer (+ the controller in real time)
    # lockstep: the probe acknowledges the steps in place of a recorder (see _Probe), holding the loop
    # within HOLD_WITHIN steps of the injection's start until every injection has reached its readers
    probe = _Probe(ros_env.domain_id, inject=True, rate=rate, gate_pose=pose_readers, ack=not realtime)
    out = _Lines()
    result: dict = {}
    # (real time: a scenario that survives held commands; this test is about rejections, not the law)
    extra = {"all": {"control_rate": rate}, **({"controller": RT_HOVER} if realtime else {})}
    # the probe is a second publisher on the loop's inputs, on purpose (lockstep would stop: single_publisher)
    plant = {"wait_for_subscribers": pose_readers, "wait_for_recorder": not realtime, "single_publisher": False}
    if not realtime:  # a pose resent is a command lost (asserted below), not a machine starved for 1 s by load
        plant["resend_after"] = 30.0
    run = threading.Thread(target=lambda: result.update(res=launch(
        CONFIG, "gpebo", domain_id=ros_env.domain_id, timing=timing, duration=duration, extra_params=extra,
        # the controller's commands reach the probe from step 0 (gate.InputGate): plant, observer, probe
        node_params={"plant": plant, "controller": {"wait_for_subscribers": 3, "single_publisher": False},
                     "observer": {"single_publisher": False}}, stream=out, timeout=90)))
    try:
        run.start()
        out.wait_for("all topics matched", 60)
        started = time.monotonic()
        deadline = started + 10
        while probe.k < 5 and time.monotonic() < deadline:
            time.sleep(0.01)
        # interleaved: every kind meets the loop in a different state
        probe.inject_all(KINDS * PER_KIND, hold_within=HOLD_WITHIN)
        deadline = time.monotonic() + 10
        while probe.schedule and time.monotonic() < deadline:
            time.sleep(0.05)
        injected_by = time.monotonic()
        run.join(120)
        probe.drain()
    finally:
        probe.close()
    res = result["res"]
    assert res.returncode == 0, "\n".join(res.output[-30:])
    assert not probe.schedule, f"injection incomplete: {probe.sent}"
    sent = probe.sent
    assert all(sent.get(k) == PER_KIND for k in KINDS), sent

    # the run finished every step
    rep = res.report
    assert rep["steps"] == int(round(duration * rate)), rep
    log = _warnings(res.output)
    # the controller: every command it published is finite and well formed; it answered every pose, never a
    # step ahead. In real time: most poses. A NaN pose stamped ahead (the 3rd one, injected within the first
    # 0.1 s of the injections) must not have made it take the real estimates for stale ones and fall silent,
    # which would leave a few percent; a loaded machine drops some (seen: 88 % answered with 4 CPU hogs)
    steps = rep["steps"]
    commands = probe.controller_commands()
    _assert_commands_finite(commands, minimum=steps if not realtime else steps // 2)
    if not realtime:  # every step's command was seen (and the answer to the final pose, maybe)
        assert set(range(steps)) <= {t // probe.period for t, _, _ in commands} <= set(range(steps + 1))
    assert rep["counts"]["future_commands"] == 0, (rep["counts"], log)
    # the plant counted each bad command under its reason, and used none
    by_reason = rep["rejected_by_reason"]
    assert by_reason.get("non_finite") == PER_KIND, by_reason
    assert by_reason.get("bad_names") == PER_KIND, by_reason
    assert by_reason.get("bad_length") == PER_KIND, by_reason
    assert by_reason.get("malformed") == PER_KIND, by_reason
    assert rep["counts"]["rejected"] == 4 * PER_KIND, rep["counts"]
    counts = rep["counts"]
    old = counts["duplicate_commands"] + counts["out_of_order"]
    assert old >= 2 * PER_KIND, counts  # the echoes (or the originals they overtook) and the stale ones
    if not realtime:  # + the probe's handshake command of step 0 (see _Probe._inject)
        assert counts["duplicate_commands"] == 2 * PER_KIND + 1, counts
        assert counts["republished"] == 0, (counts, log)
    # the observer too (NaN poses count as non_finite): its end-of-run report, printed when the launcher
    # stops it. (Its 1 Hz diagnostics were read here before: the last ones published before the stop could
    # predate the last injections -- 11 of 12 per kind seen -- so they are no end-of-run figure.)
    observer = {k: res.reports["observer"]["rejected_by_reason"].get(k, 0) for k in OBSERVER_EXPECTED}
    assert observer == OBSERVER_EXPECTED, (observer, res.reports["observer"], f"injected "
                                           f"{injected_by - started:.1f} s after the start of a {duration:g} s run")
    # every rotor_speeds message the probe could not decode is one of its own truncated injections
    assert probe.undecodable == PER_KIND, (probe.undecodable, PER_KIND)


# ----------------------------------------------------------------------------- controller killed

def test_watchdog_applies_its_action_after_the_controller_is_killed(ros_env, tmp_path):
    """SIGKILL the controller 1 s into a 4 s real-time run (watchdog: 0.1 s, hover, as in the config)."""
    wd = SCENARIO.plant.watchdog
    assert wd.action == "hover"
    duration = 4.0
    # the controller's own stale-estimate fallback also commands exact hover speeds: on a loaded machine
    # (seen with two CPU hogs: 53 hover periods before the kill) they would mix with the watchdog's. This
    # test is about the plant's watchdog, so the controller waits 1 s for estimates before it falls back
    overrides = _realtime_overrides(tmp_path, duration, estimate_timeout=1.0)
    trace = tmp_path / "trace.npz"
    # sees the controller's commands: when the run is 1 s in. Matched before the run starts (a probe that
    # joins once the run is under way can take seconds to discover the nodes under load: seen at step 1907
    # of 2000): it opens a pose subscription once it hears the controller (gate_pose), and the plant waits
    # for three pose subscribers, so the probe cannot stand in for the observer or the controller
    probe = _Probe(ros_env.domain_id, gate_pose=3)
    nodes = [_Node("observer", ros_env, overrides, "timing:=realtime"),
             _Node("controller", ros_env, overrides, "timing:=realtime")]
    plant = _Node("plant", ros_env, overrides, f"trace_path:={trace}", "wait_for_subscribers:=3")
    nodes.append(plant)
    try:
        plant.out.wait_for("all topics matched", 60)
        probe.wait_for_step(int(RT_RATE), 30)
        killed_at = probe.k  # the newest command's step when the controller dies
        nodes[1].kill()
        plant.proc.wait(30)
    finally:
        _stop_all(nodes)
        if probe is not None:
            probe.close()
    assert plant.proc.returncode == 0, plant.out.text()[-3000:]
    rep = plant.report()
    n = int(round(duration * RT_RATE))
    assert rep["steps"] == n
    ticks = rep["counts"]["watchdog_ticks"]
    assert ticks > 0, rep["counts"]
    line = plant.out.wait_for("watchdog: no fresh command", 0)
    assert f"for {wd.timeout:g} s" in line and line.endswith(": hover"), line

    omega = np.load(trace)["omega"]
    assert omega.shape == (n, 4) and np.isfinite(omega).all()
    hover = np.all(omega == HOVER, axis=1)
    # the episode the kill starts. A loaded machine can stall the controller for > 0.1 s before the kill
    # (seen at load 10: hover from step 87, then commands again): the watchdog rightly acts then too, and
    # those ticks count, but the kill's episode is the one that must last to the end
    # Under load the probe (in this test's process) may not have seen the controller's newest commands when
    # the kill is sent (seen at load 19: a command arrived after a stall's hover past killed_at): the kill's
    # episode is the final hover stretch, after the last command the plant integrated
    assert hover[-1], "hover until the end of the run (the controller never came back)"
    first = int(np.nonzero(~hover)[0][-1]) + 1
    stalled = rep["lateness_ms"]["max"] * 1e-3 * RT_RATE
    late_by = first - killed_at  # its start after the kill: the timeout, a stall, commands the probe missed
    assert late_by <= 1.3 * wd.timeout * RT_RATE + 2 + stalled + 0.5 * RT_RATE, (first, killed_at, stalled)
    assert int(hover.sum()) == ticks  # one watchdog tick = one period integrated at hover speed
    # before it, the last command was held for watchdog.timeout (ticks are wall-clock periods)
    last_fresh = first - 1
    while last_fresh > 0 and np.array_equal(omega[last_fresh - 1], omega[first - 1]):
        last_fresh -= 1
    held = first - last_fresh
    expected = wd.timeout * RT_RATE
    # ticks follow the wall clock, but a plant that was stalled runs its overdue ticks at once (seen:
    # Fast DDS blocking the plant's pose writes for up to ~0.3 s after the controller's SIGKILL), and
    # the watchdog then acts on the first of them: fewer ticks held, as many as the stall is long
    assert max(1.0, 0.8 * expected - stalled) <= held <= 1.3 * expected + 2, (held, expected, rep["lateness_ms"])
    assert 0.5 * RT_RATE < first < n - 0.5 * RT_RATE  # the kill was mid-run


def test_a_controller_killed_mid_run_ends_the_launch_naming_it(ros_env):
    out = _Lines()
    result: dict = {}
    run = threading.Thread(target=lambda: result.update(res=launch(
        CONFIG, "gpebo", domain_id=ros_env.domain_id, timing="realtime", duration=20.0, stream=out, timeout=60,
        extra_params={"all": {"control_rate": RT_RATE}, "controller": RT_FILTER})))
    run.start()
    try:
        out.wait_for("all topics matched", 60)  # the run is under way: kill now (nothing here needs a later kill)
        pids = _children(NODE_MODULES["controller"])
        assert len(pids) == 1, pids
        owned = shm.owned_segments(pids[0])
        os.kill(pids[0], signal.SIGKILL)
    finally:
        run.join(60)
    # the launcher removed the shared memory the killed controller owned (nothing was left to remove)
    assert shm.remove_orphaned(owned) == [], owned
    res = result["res"]
    tail = "\n".join(res.output[-40:])
    assert res.failed == "controller" and res.returncode == -signal.SIGKILL, (res.failed, res.returncode, tail)
    assert any("error: node 'controller' exited with code -9" in line for line in res.output), tail
    assert res.returncodes["controller"] == -signal.SIGKILL
    assert all(code is not None for code in res.returncodes.values()), res.returncodes  # all stopped
    assert res.returncodes["plant"] == 0 and res.returncodes["observer"] == 0, (res.returncodes, tail)


# ----------------------------------------------------------------------------- observer restarted

@pytest.mark.timing_sensitive
def test_controller_hovers_without_estimates_and_resumes_when_they_return(ros_env, tmp_path):
    """SIGKILL the observer 1 s into a real-time run, start a new one 0.5 s later.

    The run (30 s planned) is stopped once the law has run 1 s again: how long the new observer
    takes to receive its first pose varies (seen: 1-6 s after it is up; Fast DDS discovery after a
    SIGKILL), so a fixed duration could end before it.
    """
    period = codec.period_ns(RT_RATE)
    overrides = _realtime_overrides(tmp_path, 120.0)  # stopped by the test once the law is back
    probe = _Probe(ros_env.domain_id, gate_pose=3)  # the plant waits for it, the observer and the controller
    observer = _Node("observer", ros_env, overrides, "timing:=realtime")
    controller = _Node("controller", ros_env, overrides, "timing:=realtime")
    plant = _Node("plant", ros_env, overrides, "wait_for_subscribers:=3")
    nodes = [observer, controller, plant]

    def law_commands_since(k0: int) -> int:
        return sum(1 for t, _, v in probe.controller_commands() if t // period >= k0 and any(w != HOVER for w in v))

    def law_at_the_end() -> bool:
        newest = sorted(probe.controller_commands(), key=lambda c: c[0])[-int(RT_RATE // 2):]
        return all(any(w != HOVER for w in v) for _, _, v in newest)

    try:
        plant.out.wait_for("all topics matched", 60)
        probe.wait_for_step(int(RT_RATE), 30)  # 1 s into the run
        k_kill = probe.k
        observer.kill()
        stale_line = controller.out.wait_for("estimates stale at step", 5)
        probe.wait_for_step(int(stale_line.split("step ")[1].split()[0]) + int(0.5 * RT_RATE), 30)  # 0.5 s out
        restarted = _Node("observer", ros_env, overrides, "timing:=realtime")
        nodes.append(restarted)
        back = controller.out.wait_for("control resumed", 20)
        k_back = int(back.split("step ")[1].split(":")[0])
        deadline = time.monotonic() + 10  # the law for 1 s, the newest 0.5 s of it uninterrupted
        while not (law_commands_since(k_back) >= RT_RATE and law_at_the_end()) and time.monotonic() < deadline:
            time.sleep(0.1)
        commands = probe.controller_commands()
        hovered = sum(1 for _, _, v in commands if all(w == HOVER for w in v))
        deadline = time.monotonic() + 5  # the controller's next diagnostics cover these commands
        while (probe.counter("controller", "stale_steps") + probe.counter("controller", "fallback_steps") < hovered
               and time.monotonic() < deadline):
            time.sleep(0.05)
        stale_steps = probe.counter("controller", "stale_steps")
        fallback_steps = probe.counter("controller", "fallback_steps")
        assert plant.proc.poll() is None, "the plant kept running throughout\n" + plant.out.text()[-3000:]
    finally:
        _stop_all(nodes)
        probe.close()

    cmds = sorted((t // period, tuple(v)) for t, _, v in commands)
    _assert_commands_finite([(k, list(ROTOR_NAMES), v) for k, v in cmds], minimum=int(0.9 * cmds[-1][0]))
    # the stale episodes (their first step) the controller reported from the kill to the snapshot
    stale_at = [int(line.split("step ")[1].split()[0]) for line in controller.out.text().splitlines()
                if "estimates stale at step" in line]
    stale_at = [k for k in stale_at if k_kill <= k <= cmds[-1][0]]
    assert stale_at, controller.out.text()[-3000:]
    k_stale = stale_at[0]
    is_hover = {k: all(w == HOVER for w in v) for k, v in cmds}
    before = [h for k, h in is_hover.items() if k_kill - 0.2 * RT_RATE <= k < k_kill]
    assert before and not any(before), "the control law ran before the observer was killed"
    # from the first stale pose: hover on all rotors until the first new estimate, then the law
    # (from a little later: the poses that came before their estimates were answered with hover)
    later = [k for k in sorted(is_hover) if k >= k_stale]
    first_law = next(k for k in later if not is_hover[k])
    runs = [(h, sum(1 for _ in g)) for h, g in itertools.groupby(is_hover[k] for k in later)]
    assert first_law >= k_back, (k_stale, k_back, first_law)
    assert runs[0][0] and runs[0][1] >= 0.5 * RT_RATE, f"hover through the outage (kill to new observer): {runs}"
    # a freshly started observer may fall behind once or twice more while it warms up: each hover
    # stretch is a stale episode the controller reported; the run ends under the control law
    assert sum(1 for h, _ in runs if h) == len(stale_at), (runs, stale_at)
    assert not runs[-1][0] and runs[-1][1] >= RT_RATE // 2, f"the control law ran at the end: {runs}"
    # and the controller counted every hover command as a fallback
    assert sum(is_hover.values()) <= stale_steps + fallback_steps, (sum(is_hover.values()), stale_steps)


# ----------------------------------------------------------------------------- recording + crash

@pytest.mark.parametrize("victim, storage", [("plant", "mcap"), ("observer", "sqlite3")])
def test_bag_is_readable_after_a_loop_node_is_killed(ros_env, tmp_path, victim, storage):
    """SIGKILL one loop node 2 s into a recorded lockstep launch: the bag still opens with rosbags."""
    from rosbags.rosbag2 import Reader

    from quad_gpebo_control.bag import open_bag, repair_bag

    bag = tmp_path / "bag"
    out = _Lines()
    result: dict = {}
    probe = None
    run = threading.Thread(target=lambda: result.update(res=launch(
        CONFIG, "gpebo", domain_id=ros_env.domain_id, duration=30.0, stream=out, timeout=90,
        record={"bag_path": str(bag), "storage": storage})))
    run.start()
    try:
        out.wait_for("all topics matched", 60)
        probe = _Probe(ros_env.domain_id)  # (started now: see the watchdog test) the kill comes at step 1000
        probe.wait_for_step(1000, 60)
        pids = _children(NODE_MODULES[victim])
        assert len(pids) == 1, pids
        os.kill(pids[0], signal.SIGKILL)
    finally:
        run.join(90)
        if probe is not None:
            probe.close()
    res = result["res"]
    assert res.failed == victim and res.returncode == -signal.SIGKILL, (res.failed, res.returncode)
    assert res.returncodes["recorder"] == 0, "\n".join(res.output[-30:])

    report = repair_bag(bag)  # a no-op on a bag that opens
    assert report.status == "intact", report
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert sum(1 for _ in reader.messages()) == reader.message_count
    # the recorder gates the lockstep plant (it acknowledges each step), so the bag holds at least the
    # 1000 steps the probe saw before the kill
    assert counts["/quad/pose"] >= 1000, counts
    for topic in ("/quad/rotor_speeds", "/quad/estimate/odometry", "/quad/ground_truth/odometry"):
        assert counts[topic] > 0, counts
    period = codec.period_ns(SCENARIO.plant.control_rate)
    with open_bag(bag) as b:
        steps = []
        for m in b.messages("/quad/pose", raw=True):
            k, pose = codec.POSE.decode(m.msg, period)  # a valid pose, on a step
            assert all(math.isfinite(v) for v in pose)
            assert m.t_ns == k * period  # the bag's time line is the header stamp
            steps.append(k)
    assert steps == sorted(steps) and steps[0] == 0, steps[:5]



@pytest.mark.integration
def test_a_diverging_plant_ends_the_run_with_one_error_line(ros_env):
    """Injected: an initial state whose rates overflow within a step. Must: exit 3, one 'error:' line, no traceback."""
    from quad_sim.launch import launch

    result = launch(REPO / "config" / "paper.yaml", "gpebo", duration=1.0, domain_id=ros_env.domain_id, quiet=True,
                    extra_params={"plant": {"initial_state": [0.0] * 9 + [1e300] * 3}})
    plant_lines = [line for line in result.output if line.startswith("[plant]")]
    assert result.returncode != 0 and result.failed == "plant"
    assert result.returncodes["plant"] == 3
    errors = [line for line in plant_lines if "error" in line.lower()]
    assert len(errors) == 1 and "error: the simulated vehicle diverged at t = " in errors[0], plant_lines
    assert not any("Traceback" in line for line in plant_lines)
