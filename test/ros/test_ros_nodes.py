"""The three nodes as real processes over DDS (loopback, one ROS domain per test).

* lockstep through the nodes reproduces the offline loop (:func:`simulation.simulate`);
* a plain rclpy node that knows only the standard message types sees consistent stamps;
* a bad parameter ends a node with exit code 2 and one ``error:`` line;
* run-time parameter changes go through the on-set callback;
* a real-time run completes and reports its counters; a dead node ends a launch.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from helpers.procs import node_and_probe
from helpers.realtime import RT_HOVER
from quad_sim.offline import simulation
from quad_sim.offline.metrics import tracking_metrics
from quad_gpebo_control.params import load_scenario
from quad_gpebo_control.frames import unwrap
from quad_gpebo_control.ros import codec, topics
from quad_sim.launch import launch, run_via_nodes

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"

pytestmark = pytest.mark.integration


# ----------------------------------------------------------------------------- equality with offline

@pytest.mark.parametrize("scheme", ["gpebo", pytest.param("eso", marks=pytest.mark.slow),
                                    pytest.param("nftsm", marks=pytest.mark.slow)])
def test_lockstep_through_the_nodes_equals_the_offline_loop(ros_env, scheme):
    duration = 10.0
    nodes = run_via_nodes(CONFIG, [scheme], duration=duration, domain_id=ros_env.domain_id, timeout=120)
    kind = {"nftsm": "none"}.get(scheme, scheme)
    log = simulation.simulate(load_scenario(CONFIG).with_observer(kind), duration=duration)
    offline = tracking_metrics(log.t, log.position_error[:, 0])
    got = nodes["schemes"][scheme]
    # The nodes call the offline kernels and the offline loop makes the nodes' conversions (pose quaternion
    # round trip, odometry twist, yaw unwrap): the same arithmetic, so the same numbers (rotor speeds bit for bit).
    for metric in ("ISE", "IAE"):
        for axis in "xyz":
            assert got[metric][axis] == pytest.approx(offline[metric][axis], rel=1e-12), (metric, axis)
    run = nodes["runs"][scheme]
    assert run["steps"] == 10_000
    assert run["counts"]["republished"] == 0 and run["counts"]["rejected"] == 0


# ----------------------------------------------------------------------------- another stack

def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class _Listener:
    """A plain rclpy node in this process: standard message types only, its own context and domain."""

    TOPICS = ("pose", "estimate/odometry", "estimate/disturbance", "reference", "rotor_speeds")

    def __init__(self, domain_id: int):
        import rclpy
        from geometry_msgs.msg import AccelStamped, PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from sensor_msgs.msg import JointState
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("other_stack", namespace="/quad", context=self.context)
        self.got = {t: [] for t in self.TOPICS}
        self.types = dict(zip(self.TOPICS, (PoseStamped, Odometry, AccelStamped, MultiDOFJointTrajectory,
                                            JointState)))
        # pose last, as the recorder gates its own (recorder_node gate_topic): the plant starts once the pose
        # subscription is matched, and by then every other subscription has matched its publisher, so no
        # message of the first steps can be dropped by a reader that has not matched its writer yet
        # and it acknowledges each step once it has all five messages of it (recorder/ack, as the recorder
        # does; the plant runs with wait_for_recorder): in Python it cannot keep up with a lockstep loop on
        # a loaded machine (seen: estimates lost from step 766 on), and a gated loop waits for it instead
        from rosgraph_msgs.msg import Clock

        self.newest = {t: -1 for t in self.TOPICS}
        self.acked = -1
        self.ack = Clock()
        self.ack_pub = self.node.create_publisher(Clock, "recorder/ack", 1000)
        self.others = [self._subscribe(topic) for topic in self.TOPICS if topic != "pose"]
        self.pose = None
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _subscribe(self, topic):
        return self.node.create_subscription(self.types[topic], topic, lambda m: self._on_message(topic, m), 1000)

    def _on_message(self, topic, msg) -> None:
        self.got[topic].append(msg)
        self.newest[topic] = max(self.newest[topic], _stamp_ns(msg))
        step = min(self.newest.values())
        if step > self.acked:
            self.acked = step
            self.ack.clock.sec, self.ack.clock.nanosec = divmod(step, 1_000_000_000)
            self.ack_pub.publish(self.ack)

    def _spin(self):
        while not self.stop.is_set() and self.context.ok():
            if self.pose is None and all(sub.get_publisher_count() > 0 for sub in self.others):
                self.pose = self._subscribe("pose")
            self.executor.spin_once(timeout_sec=0.05)

    def close(self, settle: float = 1.0):
        time.sleep(settle)
        self.stop.set()
        self.thread.join(5)
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def test_a_plain_rclpy_node_sees_consistent_stamps(ros_env):
    period = codec.period_ns(1000.0)
    listener = _Listener(ros_env.domain_id)
    try:
        # the plant waits for the listener too (observer + listener on pose), and the observer and the
        # controller for the listener on their outputs (gate.InputGate): the listener hears step 0
        result = launch(CONFIG, "gpebo", domain_id=ros_env.domain_id, duration=1.0, quiet=True, timeout=60,
                        node_params={"plant": {"wait_for_subscribers": 2, "wait_for_recorder": True},
                                     "observer": {"wait_for_subscribers": 2},
                                     "controller": {"wait_for_subscribers": 3}})
    finally:
        listener.close()
    assert result.returncode == 0, "\n".join(result.output[-20:])
    got = listener.got

    def decoded(topic: str, entry) -> dict:
        """step -> values of the rclpy messages received, serialised again by rclpy (its padding: the
        general decoder) and decoded by the nodes' table."""
        from rclpy.serialization import serialize_message

        out = {}
        for m in got[topic]:
            k, *values = entry.decode(serialize_message(m), period)
            out[k] = values[0] if len(values) == 1 else values
        return out

    poses = decoded("pose", codec.POSE)
    estimates = decoded("estimate/odometry", codec.ODOMETRY)
    disturbances = set(decoded("estimate/disturbance", codec.DISTURBANCE))
    commands = decoded("rotor_speeds", codec.ROTOR_SPEEDS)
    references = decoded("reference", codec.REFERENCE)

    steps = set(range(1000))  # commands for steps 0..999; the plant also publishes the final pose 1000
    assert set(poses) == steps | {1000}
    assert steps <= set(estimates) <= set(poses)
    assert steps <= disturbances <= set(poses)
    assert steps <= set(commands) <= set(estimates)
    assert steps <= set(references) <= set(estimates)
    for k in steps:
        # the estimate carries the very pose it was computed from
        assert estimates[k][0][:5] == pytest.approx(poses[k][:5], abs=1e-12)
        assert unwrap(estimates[k][0][5], poses[k][5]) == pytest.approx(poses[k][5], abs=1e-12)
    # one message per step and topic (no duplicates in a clean lockstep run)
    for topic in listener.TOPICS:
        stamps = [_stamp_ns(m) for m in got[topic]]
        assert len(stamps) == len(set(stamps)), topic


# ----------------------------------------------------------------------------- parameters

def _run_node(module: str, ros_env, *params: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", module, "--ros-args", "--params-file", str(CONFIG), "-r", "__ns:=/quad"]
    for p in params:
        argv += ["-p", p]
    return subprocess.run(argv, env=ros_env.env, cwd=REPO, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("module", ["quad_sim.ros.plant_node", "quad_gpebo_control.ros.observer_node",
                                    "quad_gpebo_control.ros.controller_node"])
def test_bad_parameter_exits_2_with_one_error_line(ros_env, module):
    proc = _run_node(module, ros_env, "model.mass:=-1.0")
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: parameter 'model.mass': got -1.0; allowed:")
    assert "Traceback" not in proc.stderr + proc.stdout


@pytest.mark.parametrize("param, error", [
    ("cpu_affinity:=[4096]", "error: parameter 'cpu_affinity': CPU [4096] is not available to this process"),
    ("thread_priority:=100", "error: parameter 'thread_priority': got 100; allowed: an integer, in [0, 99]"),
])
def test_bad_scheduling_parameters_are_refused_at_start_up(ros_env, param, error):
    proc = _run_node("quad_gpebo_control.ros.controller_node", ros_env, param)
    assert proc.returncode == 2 and proc.stderr.startswith(error), proc.stderr


def test_unknown_parameter_and_bad_params_file_are_refused(ros_env, tmp_path):
    proc = _run_node("quad_gpebo_control.ros.observer_node", ros_env, "gpebo.gama:=[0.4,0.4,0.4,0.4,0.4,0.4]")
    assert proc.returncode == 2 and proc.stderr.startswith("error: parameter 'gpebo.gama'"), proc.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text(CONFIG.read_text().replace("    kind: gpebo", "    kind: gpebo\n    knd: eso"))
    argv = [sys.executable, "-m", "quad_gpebo_control.ros.observer_node", "--ros-args", "--params-file", str(bad)]
    proc = subprocess.run(argv, env=ros_env.env, cwd=REPO, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and proc.stderr.startswith("error: parameter 'knd'"), proc.stderr


def test_run_time_parameter_changes_are_validated(ros_env):
    import rclpy
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    with node_and_probe("quad_gpebo_control.ros.observer_node", ros_env, REPO, "param_test", "--params-file",
                        str(CONFIG), "-r", "__ns:=/quad") as (proc, node, context):
        client = AsyncParameterClient(node, "/quad/observer")
        assert client.wait_for_services(timeout_sec=20.0)

        def set_(name, value):
            future = client.set_parameters([Parameter(name, value=value)])
            rclpy.spin_until_future_complete(node, future, timeout_sec=10.0,
                                             executor=rclpy.executors.SingleThreadedExecutor(context=context))
            return future.result().results[0]

        def get(name):
            future = client.get_parameters([name])
            rclpy.spin_until_future_complete(node, future, timeout_sec=10.0,
                                             executor=rclpy.executors.SingleThreadedExecutor(context=context))
            return parameter_value_to_python(future.result().values[0])

        bad = set_("gpebo.gamma", [0.4, 0.4, -1.0, 0.4, 0.4, 0.4])
        assert not bad.successful and "gpebo.gamma" in bad.reason
        bad = set_("gpebo.rho", 1.5)
        assert not bad.successful
        ro = set_("kind", "eso")
        assert not ro.successful and "read-only" in ro.reason
        ok = set_("gpebo.rho", 0.3)
        assert ok.successful, ok.reason
        assert get("gpebo.rho") == pytest.approx(0.3)
        ok = set_("gpebo.gamma", [0.4] * 6)
        assert ok.successful, ok.reason
    assert proc.returncode == 0, proc.output


# ----------------------------------------------------------------------------- launcher

def test_realtime_run_reports_its_counters(ros_env):
    result = launch(CONFIG, "gpebo", domain_id=ros_env.domain_id, timing="realtime", duration=2.0, quiet=True,
                    extra_params={"all": {"control_rate": 500.0}, "controller": RT_HOVER}, timeout=60)
    assert result.returncode == 0, "\n".join(result.output[-20:])
    rep = result.report
    assert rep["timing"] == "realtime" and rep["steps"] == 1000
    # the schedule: tick k at start + k / rate, never earlier; the last one may be late by the measured
    # lateness (+ 0.5 s for integrating and publishing it, and the end of the run, on a loaded machine)
    assert 2.0 <= rep["wall_s"] <= 2.0 + rep["lateness_ms"]["max"] * 1e-3 + 0.5, (rep["wall_s"], rep["lateness_ms"])
    counts = rep["counts"]
    for key in ("missed_deadlines", "late", "missing", "stale_ticks", "watchdog_ticks"):
        assert key in counts
    # how they relate, whatever the load: a step whose command came late or never was integrated with an
    # older one (a stale tick); a missed deadline is a tick more than one period late
    assert counts["late"] + counts["missing"] <= counts["stale_ticks"] <= rep["steps"], counts
    assert counts["missed_deadlines"] <= rep["steps"]
    assert (counts["missed_deadlines"] > 0) == (rep["lateness_ms"]["max"] > 2.0), (counts, rep["lateness_ms"])
    # the launcher's summary carries them, the watchdog's included
    assert (f"watchdog ticks {counts['watchdog_ticks']}, missed deadlines {counts['missed_deadlines']}, "
            f"late {counts['late']}, missing {counts['missing']}") in result.summary, result.summary


def test_a_node_that_dies_ends_the_launch_naming_it(ros_env):
    result = launch(CONFIG, "gpebo", domain_id=ros_env.domain_id, duration=1.0, quiet=True, timeout=60,
                    extra_params={"controller": {"model.mass": -1.0}})
    assert result.returncode == 2 and result.failed == "controller"
    assert any("error: node 'controller' exited with code 2" in line for line in result.output)
    assert any("error: parameter 'model.mass'" in line for line in result.output)
    assert all(code is not None for code in result.returncodes.values())  # everyone was stopped


@pytest.mark.parametrize("module, node, timing, expected", [
    ("quad_gpebo_control.ros.controller_node", "controller", "lockstep",
     {"/quad/estimate/odometry", "/quad/estimate/disturbance", "/clock"}),
    ("quad_gpebo_control.ros.controller_node", "controller", "realtime",
     {"/quad/estimate/odometry", "/quad/estimate/disturbance", "/quad/pose"}),
    ("quad_gpebo_control.ros.observer_node", "observer", "lockstep", {"/quad/pose", "/quad/rotor_speeds", "/clock"}),
])
def test_subscriptions_follow_the_contract(ros_env, module, node, timing, expected):
    """What each node subscribes to (the controller never to ground truth)."""
    params = ["-p", f"timing:={timing}"] + (["-p", "use_sim_time:=true"] if timing == "lockstep" else [])
    with node_and_probe(module, ros_env, REPO, "graph_probe", "--params-file", str(CONFIG), "-r", "__ns:=/quad",
                        *params) as (_proc, probe, _context):
        deadline = time.monotonic() + 20
        subscribed: set = set()
        while time.monotonic() < deadline:
            try:
                subscribed = {name for name, _ in probe.get_subscriber_names_and_types_by_node(node, "/quad")}
            except Exception:  # noqa: BLE001 - node not discovered yet
                subscribed = set()
            if subscribed >= expected:
                time.sleep(0.5)  # anything else would have been created together
                subscribed = {name for name, _ in probe.get_subscriber_names_and_types_by_node(node, "/quad")}
                break
            time.sleep(0.1)
    assert subscribed == expected
    assert subscribed <= contract_subscriptions(node)  # the topic contract lists every one of them


def contract_subscriptions(node: str) -> set[str]:
    """The topics ``ros/topics.py`` says ``node`` subscribes to, resolved in ``/quad``."""
    return {t.name if t.name.startswith("/") else f"/quad/{t.name}" for t in topics.ALL_TOPICS
            if node in t.subscribers}


def test_only_the_plant_knows_the_ground_truth():
    """Ground truth is for evaluation: the contract gives its topics no subscriber among the nodes."""
    truth = {t.name for t in topics.ALL_TOPICS if t.name.startswith("ground_truth/")}
    assert truth == {"ground_truth/odometry", "ground_truth/disturbance"}
    for node in ("observer", "controller"):
        assert not {f"/quad/{name}" for name in truth} & contract_subscriptions(node)


@pytest.mark.parametrize("timing", ["lockstep", "realtime"])
def test_ctrl_c_stops_a_launch_cleanly_with_partial_reports(ros_env, tmp_path, timing):
    """SIGINT to ``quad-gpebo launch`` mid-run (recording): every node stops without a FATAL line or a
    traceback and prints its partial report; the summary says where the run stopped; nothing survives."""
    import json
    import os
    import signal

    from quad_gpebo_control.bag import open_bag

    argv = [sys.executable, "-m", "quad_sim.cli", "launch", str(CONFIG), "--timing", timing,
            "--duration", "30", "--domain-id", str(ros_env.domain_id), "--output-dir", str(tmp_path / "bags"),
            "--set", "all:control_rate=500"]
    # as a launch in a terminal gets it, whatever this test runs under: a child inherits an ignored SIGINT
    # (a script run in the background by a shell without job control ignores it), and Python then installs
    # no KeyboardInterrupt handler, so the launcher would fly the whole run (seen: exit 0 after 30 s)
    proc = subprocess.Popen(argv, env=ros_env.env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines: list[str] = []
    children: list[int] = []
    try:
        for line in proc.stdout:  # until the run is under way (a condition, not a sleep)
            lines.append(line.rstrip("\n"))
            if "all topics matched" in line:
                break
        children = [int(p) for p in subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                                                   text=True).stdout.split()]
        assert len(children) == 4, (children, lines[-20:])  # recorder, observer, controller, plant
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
        lines += rest.splitlines()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = "\n".join(lines)
    assert proc.returncode == 130, text[-3000:]
    assert "FATAL" not in text and "Traceback" not in text and "Error occurred at" not in text, text[-3000:]
    reports = {}
    for line in lines:
        if "QUAD_GPEBO_REPORT " in line:
            name = line.split("]", 1)[0].lstrip("[")
            reports[name] = json.loads(line.split("QUAD_GPEBO_REPORT ", 1)[1])
    assert set(reports) == {"plant", "observer", "controller", "recorder"}, text[-3000:]
    plant = reports["plant"]
    assert plant["stopped_by"] == "SIGINT" and 0 <= plant["steps"] < 15000, plant  # (real time: maybe still arming)
    assert f"interrupted at step {plant['steps']} of 15000" in text
    assert reports["observer"]["stopped_by"] == reports["controller"]["stopped_by"] == "SIGINT"
    summary = next(line for line in lines if "summary:" in line)
    assert f"plant {plant['steps']} steps" in summary and "stopped by SIGINT" in summary, summary
    assert f"watchdog ticks {plant['counts']['watchdog_ticks']}" in summary, summary
    assert "[interrupted]" in summary, summary
    # nothing outlives the launch
    for pid in children:
        assert not os.path.exists(f"/proc/{pid}") or open(f"/proc/{pid}/stat").read().split()[2] == "Z", pid
    # the bag is complete; in lockstep the recorder gated the plant: it missed nothing
    (bag,) = (tmp_path / "bags").iterdir()
    with open_bag(bag) as b:
        assert b.topics["/quad/pose"].count >= plant["steps"]
    if timing == "lockstep":
        import re

        assert re.search(r"recorder \d+ messages, missed 0 ", summary), summary
