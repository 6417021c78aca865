"""``observer`` node: GPEBO / ESO / none behind ROS topics.

    python -m quad_gpebo_control.ros.observer_node --ros-args --params-file config/paper.yaml \\
        -r __ns:=/quad -p kind:=gpebo

Subscribes ``pose`` and ``rotor_speeds`` (and ``rotor_speeds/measured`` with ``rotor_speeds:
measured``); publishes ``estimate/odometry``
(the measured pose + estimated twist, body frame) and
``estimate/disturbance`` (estimated eta_2), both stamped with the stamp of
the pose they were computed from, and ``diagnostics``. Parameters:
:class:`~quad_gpebo_control.params.ObserverParams` (``kind`` is read-only;
``gpebo.gamma``, ``gpebo.rho`` and ``eso.bandwidth`` can be changed while
running), plus node-local ``timing`` (``lockstep`` | ``realtime``, as the
plant) and ``executor``.

Pairing pose and command
------------------------
The estimate at pose ``k`` needs the rotor speeds held over ``[t_{k-1},
t_k]``, i.e. the command stamped ``t_{k-1}``. The two arrive from different
publishers in no guaranteed order, so pose ``k`` waits until command
``k-1`` is there (the first pose resets the observer). Then
:meth:`quad_gpebo_control.kernels.stages.ObserverStage.step` runs exactly as in
the offline loop. In ``realtime`` a pose whose command is not there yet is
processed at once with the newest older command (what the plant holds).
In either mode, a newer pose (or a repeat of the waiting one, in lockstep:
the plant resends after 1 s) while one is waiting means the command was
lost: the waiting pose is processed with the newest older command
(``held_commands`` counter). The pairing is :class:`.sync.PoseCommandPairing`.

The rotor speeds the observer's model is fed (``rotor_speeds``): the command (``command``), the motor
model of it (``modelled``, default; the command itself for ``model.motor_time_constant: 0``), or the
rotors' own speeds the plant reports at pose ``k``'s stamp (``measured``, topic
``rotor_speeds/measured``): then pose ``k`` waits for those as well, paired by stamp like the command
(``held_measured`` counts the ones that were lost and replaced by the newest older report).

Rejected, never reaching the observer (throttled warning + counter on
``diagnostics``): unreadable or non-finite messages, wrong frames, stamps
that are not a step, out-of-order poses. A repeated pose stamp that was
already processed is answered with the cached estimate (idempotent).

Adaptation health (``kind: gpebo``): after every estimate the serving ARGPEBO's ``gamma Delta^2`` per
channel goes to :class:`~quad_gpebo_control.observers.gpebo.AdaptationHealth` (threshold
``gpebo.health_threshold``, writable); the steps on which some channel is below it are counted
(``adaptation_lost_steps``, diagnostics WARN), each fall below is warned, and the report carries the
per-channel record (``adaptation_health``).
"""

from __future__ import annotations

import sys

from geometry_msgs.msg import AccelStamped, PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from quad_gpebo_control.frames import unwrap
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.observers import gains_of, make_observer
from quad_gpebo_control.observers.gpebo import AdaptationHealth
from quad_gpebo_control.kernels.stages import ObserverStage
from quad_gpebo_control.params import CHANNELS, ObserverParams

from . import codec, topics
from .codec import period_ns
from .gate import InputGate
from .loop_node import LoopNode
from .qos import publisher_qos
from .sync import PoseCommandPairing

NODE_NAME = "observer"
COMMAND_MEMORY = 64  # commands kept for pairing
MAX_PENDING = 32  # lockstep: poses waiting for their command before the oldest is taken as lost
INPUT_DEPTH = 1000  # the inputs' history: a burst is processed late rather than dropped


class ObserverNode(LoopNode):
    """The observer node (see the module docstring)."""

    NODE_NAME, SCHEMA, STEP_COUNT = NODE_NAME, ObserverParams, "estimates"
    OWNED_INPUTS = (topics.POSE.name, topics.ROTOR_SPEEDS.name)
    COUNTS = ("estimates", "duplicates", "held_commands", "held_measured", "gaps", "rejected", "adaptation_lost_steps")
    WARN_COUNTS = ("rejected", "held_commands", "adaptation_lost_steps")
    COMMANDS_FROM_DDS = True  # False in the fused process (estimator_controller_node): its own controller's

    def setup(self, p: ObserverParams) -> None:
        self.rotor_codec = codec.rotor_speeds_codec(p.rotors.order)  # the topic's rotor numbering
        nominal = RigidBody.from_params(p.model)
        self.stage = ObserverStage(make_observer(p, nominal.drag), nominal, p.rotor_speeds)
        self.stage.warm()  # its kernels now, not in the first steps of the run
        # adaptation health (ARGPEBO): steps on which gamma Delta^2 of a channel is below gpebo.health_threshold
        self.health = AdaptationHealth(p.gpebo.health_threshold) if p.kind == "gpebo" else None
        self.pns = period_ns(p.control_rate)
        self.odom_data, self.dist_data = b"", b""
        self.prev_psi: float | None = None
        self.pairing = PoseCommandPairing(self.extra("timing") == "lockstep", self._estimate, self._repeat,
                                          self.reject, self.warn, self.counts, command_memory=COMMAND_MEMORY,
                                          max_pending=MAX_PENDING, measured=p.rotor_speeds == "measured")
        self.odom_pub = self.create_publisher(Odometry, topics.ESTIMATE_ODOMETRY.name, publisher_qos())
        self.dist_pub = self.create_publisher(AccelStamped, topics.ESTIMATE_DISTURBANCE.name, publisher_qos())
        # every pose and command is needed (the filters integrate them): a deep queue, so that a
        # burst (a replayed bag, a stalled machine) is processed late rather than dropped
        if self.COMMANDS_FROM_DDS:
            self.subscribe_input(JointState, topics.ROTOR_SPEEDS.name, self._on_command, INPUT_DEPTH)
        if p.rotor_speeds == "measured":  # the plant's report of its rotors, at each pose's stamp
            self.subscribe_input(JointState, topics.ROTOR_SPEEDS_MEASURED.name, self._on_measured, INPUT_DEPTH)
        # the pose (the trigger) once our answers reach their readers (gate.InputGate)
        self.gate = InputGate(self, self.extra("wait_for_subscribers"), *self.gated_outputs(),
                              lambda: self.subscribe_input(PoseStamped, topics.POSE.name, self._on_pose,
                                                           INPUT_DEPTH))
        # also pays rclpy's first-log cost (~35 ms) now rather than in the loop (later ones ~2 ms)
        self.get_logger().info(f"ready: kind {p.kind}, {self.extra('timing')}, {p.control_rate:g} Hz")

    def gated_outputs(self) -> tuple[tuple, tuple]:
        """The publishers the pose waits for (:class:`~.gate.InputGate`'s ``main`` and ``others``)."""
        return (self.odom_pub, self.dist_pub), ()

    def apply_params(self, new: ObserverParams, changed: set) -> None:
        """Apply an accepted change of writable parameters (the read-only ones rclpy refuses): the running
        observer's tunable gains (:func:`~quad_gpebo_control.observers.gains_of`); another kind's gains are
        kept for the record only."""
        self.stage.observer.set_gains(*gains_of(new))
        if self.health is not None:
            self.health.threshold = new.gpebo.health_threshold

    # ------------------------------------------------------------ messages -> core
    def _on_pose(self, msg) -> None:
        decoded = self.decode(codec.POSE.decode, msg, "a pose message")
        if decoded is not None:
            self.on_pose(*decoded)

    def on_pose(self, k: int, y: list) -> None:
        """A readable pose: to the pairing (which estimates once its command is there)."""
        self.pairing.on_pose(k, y, self._unwrap)

    def _unwrap(self, y: list) -> None:
        y[5] = unwrap(y[5], self.prev_psi)
        self.prev_psi = y[5]

    def _on_command(self, msg) -> None:
        decoded = self.decode(self.rotor_codec.decode, msg, "a rotor_speeds message")
        if decoded is not None:
            self.pairing.on_command(*decoded)

    def _on_measured(self, msg) -> None:
        decoded = self.decode(self.rotor_codec.decode, msg, "a rotor_speeds/measured message")
        if decoded is not None:
            self.pairing.on_measured(*decoded)

    # ------------------------------------------------------------ core -> messages
    def _estimate(self, k: int, y: list, omega, measured=None) -> None:
        est = self.stage.step(y, omega, measured)
        self.odom_data = codec.ODOMETRY.encode(k, self.pns, y, est.velocity)
        self.odom_pub.publish(self.odom_data)
        self.dist_data = codec.DISTURBANCE.encode(k, self.pns, est.disturbance)
        self.dist_pub.publish(self.dist_data)
        self.count_step()
        if self.health is not None:
            self._check_health(k)

    def _check_health(self, k: int) -> None:
        """Count (``adaptation_lost_steps``) and warn when a channel's ``gamma Delta^2`` is below the threshold."""
        h = self.health
        fallen = h.update(self.stage.adaptation_rates(), self.stage.lowest_rate)
        self.counts["adaptation_lost_steps"] = h.any_below
        if fallen:
            names = ", ".join(CHANNELS[i] for i in fallen)
            self.get_logger().warning(f"step {k}: the ARGPEBO stopped adapting on {names}: gamma Delta^2 below "
                                      f"gpebo.health_threshold {h.threshold:g} 1/s (set gpebo.restart_period)")

    def _repeat(self) -> None:  # a repeated pose: the cached estimate again
        self.odom_pub.publish(self.odom_data)
        self.dist_pub.publish(self.dist_data)

    # ------------------------------------------------------------ diagnostics, report
    def diagnostics_message(self) -> str:
        if self.health is not None and any(self.health.low):
            return "ARGPEBO not adapting (gamma Delta^2 below gpebo.health_threshold): set gpebo.restart_period"
        return f"kind {self.params.kind}, last step {self.pairing.last_k}"

    def report_fields(self) -> dict:
        fields = dict(kind=self.params.kind, timing=self.extra("timing"), last_step=self.pairing.last_k)
        if self.health is not None:
            fields["adaptation_health"] = self.health.report()
        return fields


def main(args=None) -> int:
    """Entry point ``observer_node``."""
    return ObserverNode.main(args)


__all__ = ["main", "NODE_NAME", "ObserverNode"]

if __name__ == "__main__":
    sys.exit(main())
