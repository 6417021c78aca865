"""What one message costs in a node, stage by stage (``quad-gpebo bench``): take, decode, step, encode, publish,
executor wake-up.

:func:`stage_costs` measures, in this process, the very calls a node makes per message: the codecs of
:mod:`.codec` on real messages, the compiled observer step and CNFTSM update, rclpy's ``publish`` of CDR
bytes and ``take_message`` of a raw subscription over loopback DDS (a reader matched in this process),
and a ping through the executor (publish one message, then ``spin_once`` until its callback ran): the
time from the publish's return to the callback, minus the take, is delivery plus the executor's wake-up.
Each figure is the median of ``repeats`` means over ``n`` calls, the ping's the median of ``n / 2`` pings
(microseconds, wall clock). Needs rclpy.

Two more tables say where a node's ~250 us per message go, in CPU time (``time.thread_time`` and
``/proc/self/task/*/stat``: what a process spends, robust to other load, unlike wall time):

* :func:`callback_costs`: the nodes' own callbacks (the very ``ObserverNode``, ``ControllerNode`` and fused
  ``estimator_controller`` code) fed real poses in this process, without DDS delivery: decode, pairing,
  compiled steps, encode and ``publish`` (to no reader), and the same with ``publish`` stubbed out
  (so the difference is rclpy's publish);
* :func:`ring_costs`: a bare rclpy ring of ``hops`` processes (raw CDR bytes of a pose, one subscription and
  one reliable publisher each, nothing else), the floor of rclpy + Fast DDS per message: cycles/s and each
  member's CPU per message by thread (``main``: rclpy's executor and the callbacks; ``dds``: Fast DDS's
  receive and event threads), for each loop of :data:`RING_LOOPS`: the executor (``events``: the nodes'
  EventsExecutor loop; ``waitset``: a loop that waits on the one subscription and takes raw bytes itself)
  and the subscription's reliability (``reliable``: the lockstep nodes' inputs; ``best effort``: the
  real-time nodes', :func:`~quad_gpebo_control.ros.qos.input_qos`).
"""

from __future__ import annotations

import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["stage_costs", "format_stage_costs", "callback_costs", "ring_costs", "format_ring_costs", "RING_LOOPS"]

RING_LOOPS = (("events", "reliable"), ("waitset", "reliable"), ("events", "best effort"))
"""The ring's loops: (executor, the subscriptions' reliability)."""


def _per_call(fn, n: int, repeats: int) -> float:
    """CPU microseconds of this thread per call of ``fn`` (less sensitive to other load than wall time)."""
    means = []
    for _ in range(repeats):
        start = time.thread_time()
        for _ in range(n):
            fn()
        means.append((time.thread_time() - start) / n * 1e6)
    return statistics.median(means)


def stage_costs(config: str | Path, *, n: int = 2000, repeats: int = 5, executor: str = "events") -> dict:
    """Microseconds per call of each stage of one loop message (module docstring), as ``{stage: us}``."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.signals import SignalHandlerOptions

    from quad_gpebo_control.kernels.stages import CompiledController
    from quad_gpebo_control.model import RigidBody
    from quad_gpebo_control.observers import Estimate, make_observer
    from quad_gpebo_control.kernels.stages import ObserverStage
    from quad_gpebo_control.params import load_scenario

    from quad_gpebo_control.ros import codec, dds
    from quad_gpebo_control.ros.qos import loop_qos, publisher_qos
    from quad_gpebo_control.ros.spin import make_executor

    sc = load_scenario(config)
    body = RigidBody.from_params(sc.plant.model)
    pns = codec.period_ns(sc.plant.control_rate)
    stage = ObserverStage(make_observer(sc.observer, RigidBody.from_params(sc.observer.model).drag),
                          RigidBody.from_params(sc.observer.model))
    controller = CompiledController(sc.controller, RigidBody.from_params(sc.controller.model))
    state = [0.0] * 12
    omega = [float(body.hover_speed())] * 4
    pose = codec.POSE.encode(1, pns, state)
    k, y = codec.POSE.decode(pose, pns)
    stage.step(y, None)
    est = stage.step(y, omega)
    out: dict[str, float] = {}
    out["decode pose"] = _per_call(lambda: codec.POSE.decode(pose, pns), n, repeats)
    out["observer step"] = _per_call(lambda: stage.step(y, omega), n, repeats)
    out["encode estimates"] = _per_call(lambda: (codec.ODOMETRY.encode(k, pns, y, est.velocity),
                                                 codec.DISTURBANCE.encode(k, pns, est.disturbance)), n, repeats)
    odom = codec.ODOMETRY.encode(k, pns, y, est.velocity)
    dist = codec.DISTURBANCE.encode(k, pns, est.disturbance)
    out["decode estimates"] = _per_call(lambda: (codec.ODOMETRY.decode(odom, pns), codec.DISTURBANCE.decode(
        dist, pns)), n, repeats)
    estimate = Estimate(velocity=est.velocity, disturbance=est.disturbance)
    t = [0.0]

    def law():
        t[0] += 1e-3
        return controller.update(t[0], y, estimate)

    ctl = law()
    out["controller step"] = _per_call(law, n, repeats)
    out["encode command"] = _per_call(lambda: (codec.ROTOR_SPEEDS.encode(k, pns, ctl.omega), codec.REFERENCE.encode(
        k, pns, ctl.reference, ctl.reference_rate)), n, repeats)

    dds.apply_dds_defaults()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node("stage_bench", context=context)
        got: list = []
        taken = node.create_publisher(PoseStamped, "stage_bench/take", publisher_qos())
        sub = node.create_subscription(PoseStamped, "stage_bench/take", got.append, loop_qos(), raw=True)
        pub = node.create_publisher(PoseStamped, "stage_bench/ping", publisher_qos())
        node.create_subscription(PoseStamped, "stage_bench/ping", got.append, loop_qos(), raw=True)
        deadline = time.monotonic() + 10
        while min(pub.get_subscription_count(), taken.get_subscription_count()) < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        handle, takes = sub.handle, []
        for _ in range(n // 2):  # one message delivered, then taken (the take alone is timed)
            taken.publish(pose)
            while True:
                start = time.perf_counter()
                with handle:
                    msg = handle.take_message(PoseStamped, True)
                if msg is not None:
                    takes.append(time.perf_counter() - start)
                    break
        out["take"] = statistics.median(takes) * 1e6
        ex = make_executor(executor, context)
        ex.add_node(node)
        spent: dict[str, list] = {"publish": [], "spin": []}

        def ping():  # one message at a time, as a loop node gets them
            start = time.perf_counter()
            pub.publish(pose)
            sent = time.perf_counter()
            while not got:
                ex.spin_once(timeout_sec=1.0)
            spent["publish"].append(sent - start)
            spent["spin"].append(time.perf_counter() - sent)
            got.clear()

        for _ in range(n // 2):
            ping()
        out["publish"] = statistics.median(spent["publish"]) * 1e6
        out["delivery + take + wake-up"] = statistics.median(spent["spin"]) * 1e6
        out["executor wake-up (+ delivery)"] = out["delivery + take + wake-up"] - out["take"]
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return out


def format_stage_costs(costs: dict) -> str:
    """The table ``quad-gpebo bench`` prints."""
    lines = [f"{'stage':>30s}{'us per call':>13s}"]
    lines += [f"{name:>30s}{us:13.1f}" for name, us in costs.items()]
    return "\n".join(lines)


# ------------------------------------------------------------------ the nodes' callbacks, in this process

def _low_median(seconds: list[float], blocks: int = 5) -> float:
    """Microseconds: the lowest of the medians of ``blocks`` consecutive blocks (the least disturbed by other load)."""
    size = max(1, len(seconds) // blocks)
    return min(statistics.median(seconds[i:i + size]) for i in range(0, len(seconds) - size + 1, size)) * 1e6


def _feed(node_calls, plant, command, n: int, pns: int, k0: int = 0) -> list[float]:
    """Thread CPU seconds of ``node_calls(pose_bytes)`` for ``n`` poses of ``plant`` flown by ``command()``."""
    from quad_gpebo_control.ros import codec

    spent = []
    for k in range(k0, k0 + n):
        data = codec.POSE.encode(k, pns, plant.state)
        start = time.thread_time()
        node_calls(data)
        spent.append(time.thread_time() - start)
        plant.step(command())
    return spent


def callback_costs(config: str | Path, *, n: int = 2000) -> dict:
    """CPU us per pose of the nodes' callbacks (lowest median of 5 blocks), fed in this process (module docstring).

    ``{"observer callbacks": us, "controller callbacks": us, "fused callback": us, "fused callback, publish
    stubbed": us}``: the separate observer's pose and command callbacks, the separate controller's two estimate
    callbacks, the fused process's one pose callback (which does both), and that again with every ``publish``
    a no-op. Nodes in a namespace of their own (``/stage_bench_<pid>``), never spun (their inputs never open), with
    the run's publish (:func:`~.lifecycle.count_publications`; no reader is matched, so nothing is written).
    """
    import rclpy
    from rclpy.logging import LoggingSeverity, set_logger_level
    from rclpy.signals import SignalHandlerOptions

    from quad_gpebo_control.params import load_scenario
    from quad_sim.offline.simulation import build_plant
    from types import SimpleNamespace

    from quad_gpebo_control.ros import codec, dds
    from quad_gpebo_control.ros.controller_node import ControllerNode
    from quad_gpebo_control.ros.estimator_controller_node import EstimatorController
    from quad_gpebo_control.ros.lifecycle import count_publications
    from quad_gpebo_control.ros.observer_node import ObserverNode

    namespace = f"stage_bench_{os.getpid()}"
    args = ["stage_bench", "--ros-args", "--params-file", str(config), "-r", f"__ns:=/{namespace}"]
    sc = load_scenario(config)
    dds.apply_dds_defaults()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for name in ("observer", "controller"):  # (their "ready" lines would land in the bench's table)
        set_logger_level(f"{namespace}.{name}", LoggingSeverity.WARN)
    out: dict[str, float] = {}
    try:
        plant = build_plant(SimpleNamespace(plant=sc.plant))
        obs, ctl = ObserverNode(), ControllerNode()
        for node in (obs, ctl):
            node.configure(args)
            count_publications(node)  # the publish of the run (LoopNode.start_executor)
        pns = obs.pns
        pending: list = []

        def observer(data):  # the pose, then (as the plant orders them) the command held before the next one
            obs._on_pose(data)
            pending[:] = [obs.odom_data, obs.dist_data]

        def controller(_pose):
            ctl._on_odometry(pending[0])
            ctl._on_disturbance(pending[1])

        def command():
            obs._on_command(ctl.cmd_data)
            return codec.ROTOR_SPEEDS.decode(ctl.cmd_data, pns)[1]

        spent_obs, spent_ctl, k = [], [], 0
        for _ in range(n):
            data = codec.POSE.encode(k, pns, plant.state)
            start = time.thread_time()
            observer(data)
            mid = time.thread_time()
            controller(data)
            spent_obs.append(mid - start)
            spent_ctl.append(time.thread_time() - mid)
            start = time.thread_time()
            omega = command()  # (the observer's command callback is its cost too)
            spent_obs[-1] += time.thread_time() - start
            plant.step(omega)
            k += 1
        out["observer callbacks"] = _low_median(spent_obs)
        out["controller callbacks"] = _low_median(spent_ctl)
        for node in (obs, ctl):
            node.destroy_node()

        fused = EstimatorController()
        fused.configure(args)
        for node in (fused.observer, fused.controller):
            count_publications(node)
        plant = build_plant(SimpleNamespace(plant=sc.plant))
        f_obs, f_ctl = fused.observer, fused.controller

        def fused_command():
            return codec.ROTOR_SPEEDS.decode(f_ctl.cmd_data, pns)[1]

        out["fused callback"] = _low_median(_feed(f_obs._on_pose, plant, fused_command, n, pns))
        publishers = [f_obs.odom_pub, f_obs.dist_pub, f_ctl.cmd_pub, f_ctl.ref_pub]
        for pub in publishers:
            pub.publish = _no_publish
        out["fused callback, publish stubbed"] = _low_median(_feed(f_obs._on_pose, plant, fused_command, n, pns,
                                                                   k0=n))
        fused.destroy_node()
    finally:
        rclpy.try_shutdown()
    return out


def _no_publish(_msg) -> None:
    return None


# ------------------------------------------------------------------ a bare rclpy ring of processes

def _ring_member(role: int, hops: int, n: int, executor: str, reliability: str) -> dict:
    """One member of the ring: take on ``ring/r{role}`` (``reliable`` or ``best effort``), publish the same bytes
    on the next; ``n`` messages."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.signals import SignalHandlerOptions

    from quad_gpebo_control.ros import codec, dds
    from quad_gpebo_control.ros.lifecycle import thread_cpu
    from quad_gpebo_control.ros.qos import input_qos, publisher_qos
    from quad_gpebo_control.ros.spin import catch_stop_signals, running

    dds.apply_dds_defaults()
    catch_stop_signals()  # SIGINT / SIGTERM end the ring between messages; the context then goes cleanly
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(f"ring_{role}")
        pub = node.create_publisher(PoseStamped, f"ring/r{(role + 1) % hops}", publisher_qos())
        seen = [0]

        def forward(msg) -> None:
            seen[0] += 1
            if role != 0 or seen[0] < n:  # member 0 ends the ring after n laps
                pub.publish(msg)

        sub = node.create_subscription(PoseStamped, f"ring/r{role}", forward,
                                       input_qos(reliability == "best effort", 1000), raw=True)
        deadline = time.monotonic() + 20
        while ((pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1) and time.monotonic() < deadline
               and running()):
            time.sleep(0.01)
        time.sleep(0.5)  # every member matched both ways
        start, cpu, threads = time.monotonic(), time.process_time(), thread_cpu()
        if role == 0:
            pub.publish(codec.POSE.encode(0, 1_000_000, [0.0] * 6))
        give_up = time.monotonic() + 60 + n / 100
        if executor == "waitset":
            from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

            wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
            handle = sub.handle
            while seen[0] < n and time.monotonic() < give_up and running():
                wait_set.clear_entities()
                wait_set.add_subscription(handle)
                wait_set.wait(100_000_000)
                while (taken := handle.take_message(PoseStamped, True)) is not None:
                    forward(taken[0])
        else:
            from quad_gpebo_control.ros.spin import make_executor, spin_for

            ex = make_executor(executor)
            ex.add_node(node)
            while seen[0] < n and time.monotonic() < give_up and running():
                spin_for(ex, 0.05)
        wall, cpu = time.monotonic() - start, time.process_time() - cpu
        after = thread_cpu()
        count = max(1, seen[0])
        time.sleep(0.3)  # the last message reaches the next member before this one goes
        return {"role": role, "messages": seen[0], "wall_s": wall, "cpu_us": cpu / count * 1e6,
                "threads_us": {k: (v - threads.get(k, 0.0)) / count * 1e6 for k, v in sorted(after.items())}}
    finally:
        rclpy.try_shutdown()


def ring_costs(*, n: int = 3000, hops: int = 3, loops=RING_LOOPS, domain_id: int | None = None) -> dict:
    """The bare ring (module docstring) for each loop: ``{"executor, reliability": {"messages" (the fewest a member
    passed on: ``n`` when the ring lost none), "cycles_per_s", "cpu_us"
    (mean over members), "threads_us": {thread kind: mean us}}}``. On ``domain_id``, else ``ROS_DOMAIN_ID``, else a
    domain leased for the ring (:class:`~.domains.DomainLease`)."""
    from quad_gpebo_control.ros.dds import child_environment
    from quad_gpebo_control.ros.domains import DomainLease

    lease = None
    if domain_id is None and os.environ.get("ROS_DOMAIN_ID", "").strip():
        domain_id = int(os.environ["ROS_DOMAIN_ID"])
    if domain_id is None:
        lease = DomainLease(f"stage_bench:{os.getpid()}:{time.monotonic_ns()}")
        domain_id = lease.domain_id
    out: dict[str, dict] = {}
    try:
        env = child_environment(domain_id)
        for executor, reliability in loops:
            procs = [subprocess.Popen([sys.executable, "-m", __name__, "ring", str(role), str(hops), str(n), executor,
                                       reliability],
                                      env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                     for role in range(hops)]
            members = []
            try:
                for proc in procs:
                    stdout, stderr = proc.communicate(timeout=120 + n / 100)
                    if proc.returncode != 0:
                        raise RuntimeError(f"ring member failed ({executor}, {reliability}): "
                                           f"{stderr.strip().splitlines()[-1:]}")
                    members.append(json.loads(stdout.strip().splitlines()[-1]))
            finally:  # (interrupted) each member stops on SIGINT and removes its shared memory; else it is killed
                for proc in procs:
                    if proc.poll() is None:
                        proc.send_signal(signal.SIGINT)
                for proc in procs:
                    try:
                        proc.wait(timeout=5)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()
            kinds = sorted({k for m in members for k in m["threads_us"]})
            out[f"{executor}, {reliability}"] = {
                "messages": min(m["messages"] for m in members),
                "cycles_per_s": members[0]["messages"] / members[0]["wall_s"],
                "cpu_us": statistics.mean(m["cpu_us"] for m in members),
                "threads_us": {k: statistics.mean(m["threads_us"].get(k, 0.0) for m in members) for k in kinds}}
    finally:
        if lease is not None:
            lease.release()
    return out


def format_ring_costs(ring: dict) -> str:
    """The ring's table: one row per loop (executor, reliability)."""
    lines = [f"{'executor, reliability':>22s}{'cycles/s':>10s}{'CPU us/msg':>12s}  by thread"]
    for loop, r in ring.items():
        split = ", ".join(f"{k} {v:.0f}" for k, v in r["threads_us"].items() if v >= 0.5)
        lines.append(f"{loop:>22s}{r['cycles_per_s']:10,.0f}{r['cpu_us']:12.0f}  {split}")
    return "\n".join(lines)


def _main(argv: list[str]) -> int:
    if len(argv) == 6 and argv[0] == "ring":
        role, hops, n, executor, reliability = int(argv[1]), int(argv[2]), int(argv[3]), argv[4], argv[5]
        print(json.dumps(_ring_member(role, hops, n, executor, reliability)), flush=True)
        return 0
    print("usage: python -m quad_sim.ros.stage_bench ring ROLE HOPS N EXECUTOR RELIABILITY", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
