"""Run-time parameters as a contract: a node applies every parameter its schema does not mark read-only.

* Every writable parameter of each node (plant, observer of each kind, controller) is set on a running
  node through its parameter services and reported back; a read-only one is refused (``read_only`` of
  the spec, carried by the descriptor). The tables below must name exactly the writable parameters, so
  a new one cannot go untested.
* The controller's rotor speeds after each change equal those of a controller built offline from the
  new parameters as at start-up and given the running one's state (command filter included), and differ
  from the unchanged controller's wherever the change can show in one step.
"""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

from helpers.procs import node_and_probe
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.observers import Estimate
from quad_gpebo_control.params import ControllerParams, build, load_scenario, parameter_specs
from quad_gpebo_control.params.spec import NODE_SCHEMAS

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"

pytestmark = pytest.mark.integration

# a new value for every writable parameter, in groups set atomically (each group one step of the
# controller's check); the controller's m, n, p, q of the attitude loop change in pairs, since one alone
# would break 1 < p/q < m/n < 2
PLANT = [
    {"disturbance.force.starts": [0.0, 5.0, 20.0, 30.0, 40.0]},
    {"disturbance.force.pieces": ["constant 0", "constant 1", "ramp 3 -0.2", "sine 3 3 1", "constant 0"]},
    {"disturbance.force.gain": [0.5, 1.0, 1.0]},
    {"disturbance.torque.starts": [0.0, 10.0, 20.0, 30.0, 45.0]},
    {"disturbance.torque.pieces": ["constant 0", "constant 2", "sine 2 2 1", "constant -1", "constant 0"]},
    {"disturbance.torque.gain": [1.0, 0.5, 1.0]},
    {"watchdog.timeout": 0.2},
    {"watchdog.action": "hover"},
]
OBSERVER = [{"gpebo.gamma": [0.4] * 6}, {"gpebo.rho": 0.3}, {"gpebo.health_threshold": 20.0},
            {"eso.bandwidth": [100.0] * 6}]
CONTROLLER = [
    {"trajectory.center": [0.5, 0.0, 2.0]},
    {"trajectory.radius": 1.5},
    {"trajectory.angular_rate": 0.4},
    {"trajectory.climb_rate": 0.2},
    {"trajectory.yaw_amplitude": 0.5},
    {"trajectory.yaw_rate": 0.3},
    {"trajectory.step": [0.5, 0.5, 0.5]},
    {"trajectory.step_time": 2.0},
    {"position.alpha": [2.0] * 3},
    {"position.beta": [1.5] * 3},
    {"position.p": [17] * 3},  # 17/13 < 7/5
    {"position.q": [15] * 3},  # 17/15
    {"position.m": [9] * 3},  # 9/5
    {"position.n": [7] * 3},  # 9/7 > 17/15
    {"position.k1": [2.0] * 3},
    {"position.k2": [1.0] * 3},
    {"attitude.alpha": [10.0] * 3},
    {"attitude.beta": [12.0] * 3},
    {"attitude.m": [13] * 3, "attitude.n": [7] * 3},  # 13/7 > 5/3
    {"attitude.p": [7] * 3, "attitude.q": [5] * 3},  # 7/5
    {"attitude.k1": [30.0] * 3},
    {"attitude.k2": [2.0] * 3},
    {"boundary_layer": 0.3},
    {"thrust_floor": 1.5},
    {"command_filter.natural_frequency": 50.0},
    {"command_filter.damping": 0.8},
    {"estimate_timeout": 0.1},
]
CHANGES = {"plant": PLANT, "observer": OBSERVER, "controller": CONTROLLER}
# changes that cannot show in one step of the paper's helix: the step trajectory's shape, a thrust floor
# the demand stays above, the lockstep controller's stale-estimate limit
UNSEEN = {"trajectory.step", "trajectory.step_time", "thrust_floor", "estimate_timeout"}
MODULES = {"plant": "quad_sim.ros.plant_node", "observer": "quad_gpebo_control.ros.observer_node",
           "controller": "quad_gpebo_control.ros.controller_node"}


def writable(node: str) -> set[str]:
    return {s.name for s in parameter_specs(NODE_SCHEMAS[node]) if not s.read_only}


@pytest.mark.parametrize("node", sorted(CHANGES))
def test_the_tables_name_every_writable_parameter(node):
    names = [name for group in CHANGES[node] for name in group]
    assert len(names) == len(set(names)) and set(names) == writable(node)


class ParameterClient:
    """Set and get parameters of ``/quad/<node>`` from the probe node, spinning one executor."""

    def __init__(self, probe, context, node: str):
        import rclpy
        from rclpy.parameter_client import AsyncParameterClient

        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(probe)
        self.client = AsyncParameterClient(probe, f"/quad/{node}")
        assert self.client.wait_for_services(timeout_sec=30.0)

    def _wait(self, future):
        self.executor.spin_until_future_complete(future, timeout_sec=30.0)
        assert future.done()
        return future.result()

    def set(self, group: dict):
        from rclpy.parameter import Parameter

        future = self.client.set_parameters_atomically([Parameter(n, value=v) for n, v in group.items()])
        return self._wait(future).result

    def get(self, names: list[str]) -> dict:
        from rclpy.parameter import parameter_value_to_python

        values = self._wait(self.client.get_parameters(names)).values
        return {n: parameter_value_to_python(v) for n, v in zip(names, values, strict=True)}


@pytest.mark.parametrize("node, kind", [("plant", None), ("observer", "gpebo"), ("observer", "eso"),
                                        ("controller", None)])
def test_every_writable_parameter_is_applied_and_reported(ros_env, node, kind):
    args = ["-p", f"kind:={kind}"] if kind else []
    with node_and_probe(MODULES[node], ros_env, REPO, "param_probe", "--params-file", str(CONFIG),
                        "-r", "__ns:=/quad", *args) as (proc, probe, context):
        params = ParameterClient(probe, context, node)
        refused = params.set({"model.mass": 3.0})
        assert not refused.successful and "read-only" in refused.reason
        for group in CHANGES[node]:
            result = params.set(group)
            assert result.successful, (group, result.reason)
        want = {n: v for group in CHANGES[node] for n, v in group.items()}
        assert params.get(sorted(want)) == want
        assert params.get(["model.mass"]) == {"model.mass": 2.0}
    assert proc.returncode == 0, proc.output


# ----------------------------------------------------------------------------- the controller's output

RATE = 1000.0


def inputs(k: int) -> tuple[list, list, list]:
    """Pose, velocity estimate and disturbance estimate of step ``k`` (near the helix's start, off it)."""
    y = [0.9 + 1e-3 * k, 0.1, 1.9, 0.05, -0.03, 0.1]
    return y, [0.1, -0.1, 0.05, 0.01, 0.02, -0.01], [0.3, -0.2, 0.1, 0.05, -0.05, 0.02]


def flat(params) -> dict:
    """Every schema parameter's value by its dotted name."""
    out = {}
    for spec in parameter_specs(type(params)):
        value = params
        for part in spec.name.split("."):
            value = getattr(value, part)
        out[spec.name] = value
    return out


class Twin:
    """The node's controller offline: each change builds a new controller as at start-up from the new
    parameters and hands it the running one's state; ``stay`` is the unchanged controller's answer."""

    def __init__(self, params: ControllerParams):
        from quad_gpebo_control.kernels.stages import CompiledController

        self.make = lambda p: CompiledController(p, RigidBody.from_params(p.model))
        self.params, self.ctrl = params, self.make(params)

    def change(self, group: dict) -> None:
        self.params = build(ControllerParams, {**flat(self.params), **group})
        fresh = self.make(self.params)
        fresh.state[:] = self.ctrl.state
        self.ctrl = fresh

    def step(self, k: int, y, velocity, eta):
        return self.ctrl.update(k / RATE, y, Estimate(velocity=velocity, disturbance=eta)).omega


def test_controller_output_follows_every_change(ros_env):
    """Lockstep controller fed estimates by the probe; after each change its rotor speeds equal the twin's
    bit for bit, and differ from the unchanged controller's except for :data:`UNSEEN`."""
    from geometry_msgs.msg import AccelStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState

    from quad_gpebo_control.ros import codec, qos

    pns = codec.period_ns(RATE)
    twin = Twin(load_scenario(CONFIG).controller)
    unseen = set()
    with node_and_probe(MODULES["controller"], ros_env, REPO, "output_probe", "--params-file", str(CONFIG),
                        "-r", "__ns:=/quad") as (proc, probe, context):
        got: dict[int, list] = {}
        probe.create_subscription(JointState, "/quad/rotor_speeds",
                                  lambda data: got.__setitem__(*codec.ROTOR_SPEEDS.decode(data, pns)),
                                  qos.loop_qos(), raw=True)
        odom_pub = probe.create_publisher(Odometry, "/quad/estimate/odometry", qos.publisher_qos())
        dist_pub = probe.create_publisher(AccelStamped, "/quad/estimate/disturbance", qos.publisher_qos())
        params = ParameterClient(probe, context, "controller")

        def answer(k: int):
            y, velocity, eta = inputs(k)
            odom, dist = codec.ODOMETRY.encode(k, pns, y, velocity), codec.DISTURBANCE.encode(k, pns, eta)
            _, y, velocity = codec.ODOMETRY.decode(odom, pns)  # what the node sees
            odom_pub.publish(odom)
            dist_pub.publish(dist)
            for _ in range(1000):
                if k in got:
                    break
                params.executor.spin_once(timeout_sec=0.01)
            return got.get(k), (y, velocity, codec.DISTURBANCE.decode(dist, pns)[1])

        for _ in range(3000):  # until the controller reads our estimates
            if odom_pub.get_subscription_count() and dist_pub.get_subscription_count():
                break
            params.executor.spin_once(timeout_sec=0.01)
        live, seen = answer(0)
        assert live == twin.step(0, *seen)
        for k, group in enumerate(CONTROLLER, start=1):
            assert params.set(group).successful, group
            stay = copy.deepcopy(twin.ctrl)
            twin.change(group)
            live, seen = answer(k)
            want = twin.step(k, *seen)
            assert live == want, (group, live, want)  # bit for bit
            if stay.update(k / RATE, seen[0], Estimate(velocity=seen[1], disturbance=seen[2])).omega == want:
                unseen.update(group)
    assert unseen == UNSEEN
    assert proc.returncode == 0, proc.output
