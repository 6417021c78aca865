"""What one message costs in a node, stage by stage (``quad-gpebo bench``): take, decode, step, encode, publish,
executor wake-up.

:func:`stage_costs` measures, in this process, the very calls a node makes per message: the codecs of
:mod:`.codec` on real messages, the compiled observer step and CNFTSM update, rclpy's ``publish`` of CDR
bytes and ``take_message`` of a raw subscription over loopback DDS (a reader matched in this process),
and a ping through the executor (publish one message, then ``spin_once`` until its callback ran): the
time from the publish's return to the callback, minus the take, is delivery plus the executor's wake-up.
Each figure is the median of ``repeats`` means over ``n`` calls, the ping's the median of ``n / 2`` pings
(microseconds, wall clock). Needs rclpy.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

__all__ = ["stage_costs", "format_stage_costs"]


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

    from . import codec, dds
    from .qos import loop_qos, publisher_qos
    from .spin import make_executor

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
