"""``estimator_controller`` executable: the observer and the controller in one process, one callback per pose.

    python -m quad_gpebo_control.ros.estimator_controller_node --ros-args --params-file config/paper.yaml \\
        -r __ns:=/quad

Two nodes in one process and one executor: ``observer`` and ``controller``, the very
:class:`~.observer_node.ObserverNode` and :class:`~.controller_node.ControllerNode` (same names, so the
params files, their sections, run-time parameter changes, diagnostics and reports are those of the
separate nodes). What changes is the wiring:

* the observer subscribes ``pose`` only (not ``rotor_speeds``; and ``rotor_speeds/measured`` from the plant
  with ``rotor_speeds: measured``): the command held before pose ``k`` is the one this process computed,
  handed over in-process;
* the controller subscribes nothing: the observer's estimate of pose ``k`` -- the ``estimate/odometry``
  and ``estimate/disturbance`` bytes it publishes for other stacks -- goes straight to the
  controller's handlers, in the same callback (no DDS hop, no executor wake-up). With ``timing:
  realtime`` the pose is the controller's stale-estimate time base too, as it is for the separate node.

The controller reads exactly the bytes the separate controller receives, and the observer exactly the
command bytes the separate observer receives, through the same decoders (:mod:`.codec`), so in lockstep
``estimate/odometry``, ``estimate/disturbance``, ``rotor_speeds`` and ``reference`` are byte for byte the
separate nodes' (test: test/ros/test_fused.py). Node-local parameters are the observer's and the
controller's (one section each); the executor is the observer's ``executor``.
"""

from __future__ import annotations

import sys

from .controller_node import ControllerNode
from .lifecycle import run_node
from .loop_node import LoopNode
from .observer_node import ObserverNode
from .spin import STOP_POLL, running, spin_for

__all__ = ["main", "EXECUTABLE", "EstimatorController", "FusedObserver", "FusedController"]

EXECUTABLE = "estimator_controller"


class FusedController(ControllerNode):
    """The controller without subscriptions: :meth:`on_estimate` is called by the observer in-process."""

    OWNED_INPUTS = ()  # nothing comes from DDS
    observer: "FusedObserver | None" = None

    def open_inputs(self) -> None:  # (ControllerNode's gate opens nothing here)
        return

    def on_estimate(self, odom_data: bytes, dist_data: bytes) -> None:
        """The observer's estimate of one pose: what the separate controller's two callbacks do with it."""
        self._on_odometry(odom_data)
        self._on_disturbance(dist_data)

    def send(self, k: int, omega, out) -> None:
        super().send(k, omega, out)
        if self.observer is not None:  # the command the plant will hold before pose k + 1
            self.observer.on_own_command(self.cmd_data)

    def repeat(self) -> None:
        super().repeat()
        if self.observer is not None:
            self.observer.on_own_command(self.cmd_data)


class FusedObserver(ObserverNode):
    """The observer whose commands are the in-process controller's and whose estimates go straight to it."""

    COMMANDS_FROM_DDS = False
    OWNED_INPUTS = ObserverNode.OWNED_INPUTS[:1]  # pose (its rotor_speeds come from this process)
    controller: FusedController | None = None

    def gated_outputs(self) -> tuple[tuple, tuple]:
        """The pose waits until the controller's commands reach the plant (and the estimates their readers)."""
        c = self.controller
        return (c.cmd_pub,), (self.odom_pub, self.dist_pub, c.ref_pub)

    def on_pose(self, k: int, y: list) -> None:
        if self.controller is not None and self.controller.realtime:
            self.controller.sync.on_pose(k)  # the stale-estimate time base, as the separate node's (decoded once)
        super().on_pose(k, y)

    def on_own_command(self, data: bytes) -> None:
        """The controller's command bytes, as the separate observer receives them from ``rotor_speeds``."""
        self._on_command(data)

    def _estimate(self, k: int, y: list, omega, measured=None) -> None:
        super()._estimate(k, y, omega, measured)
        if self.controller is not None:
            self.controller.on_estimate(self.odom_data, self.dist_data)

    def _repeat(self) -> None:
        super()._repeat()
        if self.controller is not None:
            self.controller.on_estimate(self.odom_data, self.dist_data)


class EstimatorController:
    """The two nodes as one for :func:`~.lifecycle.run_node` (configure, run, publishers, destroy)."""

    def __init__(self):
        self.observer, self.controller = FusedObserver(), FusedController()
        self.observer.controller, self.controller.observer = self.controller, self.observer

    def configure(self, args=None) -> None:
        self.controller.configure(args)  # (first: the observer's gate needs the controller's publishers)
        self.observer.configure(args)

    @property
    def publishers(self) -> list:
        return [*self.observer.publishers, *self.controller.publishers]

    def get_name(self) -> str:
        return EXECUTABLE

    def run(self) -> int:
        """Spin both nodes in the observer's executor until stopped; then both reports (observer first)."""
        nodes: tuple[LoopNode, ...] = (self.observer, self.controller)
        executor = self.observer.start_executor()
        executor.add_node(self.controller)
        self.controller.published = _count(self.controller)
        try:
            while running():
                spin_for(executor, STOP_POLL)
                for node in nodes:
                    node.refresh_diagnostics()
        finally:
            for node in nodes:
                node.end_of_run()
        return 0

    def destroy_node(self) -> None:
        for node in (self.observer, self.controller):
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - the context may already be gone
                pass


def _count(node):
    from .lifecycle import count_publications

    return count_publications(node)


def main(args=None) -> int:
    """Entry point ``estimator_controller_node``."""
    return run_node(EstimatorController, args)


if __name__ == "__main__":
    sys.exit(main())
