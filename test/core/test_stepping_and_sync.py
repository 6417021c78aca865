"""The plant's schedulers and watchdog (quad_sim/stepping.py) and the nodes' pairing (ros/sync.py), without ROS."""

import math
import subprocess
import sys
from types import SimpleNamespace

import pytest

from quad_gpebo_control.ros.gate import AckGate
from quad_gpebo_control.ros.sync import DUPLICATE, NEW, OLD, EstimatePairing, PoseCommandPairing, classify
from quad_sim.stepping import COUNTS, Lockstep, Realtime, Watchdog


def _counts():
    return dict.fromkeys(COUNTS, 0)


# ----------------------------------------------------------------------------- lockstep
def test_lockstep_integrates_only_the_command_of_the_current_step():
    c = _counts()
    lock = Lockstep(steps=2, gate=None, counts=c)
    assert lock.on_command(1, [1.0] * 4) == (False, None) and c["future_commands"] == 1
    assert lock.on_command(0, [2.0] * 4) == (True, [2.0] * 4)
    lock.k = 1
    assert lock.on_command(0, [2.0] * 4) == (False, None) and c["duplicate_commands"] == 1
    assert lock.on_command(1, [3.0] * 4) == (True, [3.0] * 4)
    lock.k, lock.finished = 2, True
    assert lock.on_command(2, [4.0] * 4) == (False, None)  # the answer to the final pose: not counted
    assert c["duplicate_commands"] == 1 and c["future_commands"] == 1


def test_lockstep_holds_the_command_until_the_gate_released_the_step():
    c = _counts()
    publishers = [1]
    gate = AckGate(lambda: publishers[0])
    lock = Lockstep(steps=5, gate=gate, counts=c)
    assert lock.on_command(0, [1.0] * 4) == (True, None) and c["recorder_waits"] == 1
    assert lock.on_command(0, [1.0] * 4) == (False, None)  # one is held: the repeat is a duplicate
    assert lock.release() is None  # not acknowledged yet
    gate.on_ack(0)
    assert lock.release() == [1.0] * 4 and lock.held is None and gate.acked == 0
    lock.k = 1
    gate.on_ack(1)
    gate.on_ack(0)  # an older ack changes nothing
    assert lock.release() is None and gate.acked == 1  # acked before the command: it passes at once
    assert lock.on_command(1, [2.0] * 4) == (True, [2.0] * 4)
    lock.k = 2
    assert lock.on_command(2, [3.0] * 4) == (True, None) and gate.present()
    publishers[0] = 0
    assert not gate.present()
    assert lock.ungate() == [3.0] * 4 and lock.gate is None and c["recorder_lost"] == 1
    lock.k = 3
    assert lock.on_command(3, [4.0] * 4) == (True, [4.0] * 4) and c["recorder_waits"] == 2


# ----------------------------------------------------------------------------- realtime and watchdog
def test_realtime_keeps_the_newest_command_and_counts_late_future_and_out_of_order():
    c = _counts()
    rt = Realtime(steps=10, period=0.01, hover=[5.0] * 4, counts=c)
    assert rt.cmd == [5.0] * 4 and rt.cmd_k == -1
    assert rt.on_command(0, [1.0] * 4, now=1.0) == 0 and (rt.cmd_k, rt.cmd_wall) == (0, 1.0)
    assert rt.on_command(0, [1.0] * 4, now=1.1) is None and c["duplicate_commands"] == 1
    assert rt.on_command(3, [3.0] * 4, now=1.2) is None and c["future_commands"] == 1  # not published yet
    rt.k = 2
    assert rt.on_command(1, [2.0] * 4, now=1.3) == 1 and c["late"] == 1 and rt.cmd_k == 1
    assert rt.on_command(0, [9.0] * 4, now=1.4) is None and c["out_of_order"] == 1 and rt.cmd == [2.0] * 4
    assert rt.deadline(start=100.0) == pytest.approx(100.03)
    assert rt.tick(0.005) == [2.0] * 4 and c["stale_ticks"] == 1 and c["missed_deadlines"] == 0
    rt.tick(0.02)
    assert c["missed_deadlines"] == 1 and rt.lateness == [0.005, 0.02]
    assert rt.missing(upto=3) == 1  # step 2's command never came (3 arrived early but counts as received)


@pytest.mark.parametrize(("action", "expected"), [("hold", [1.0] * 4), ("hover", [5.0] * 4), ("cut", [0.0] * 4)])
def test_watchdog_trips_once_and_recovers(action, expected):
    c = _counts()
    wd = Watchdog(hover=[5.0] * 4, counts=c)
    assert wd.select([1.0] * 4, since_command=0.05, timeout=0.1, action=action) == ([1.0] * 4, None)
    assert wd.select([1.0] * 4, since_command=0.2, timeout=0.1, action=action) == (expected, "tripped")
    assert wd.select([1.0] * 4, since_command=0.3, timeout=0.1, action=action) == (expected, None)
    assert c["watchdog_ticks"] == 2
    assert wd.select([2.0] * 4, since_command=0.0, timeout=0.1, action=action) == ([2.0] * 4, "recovered")
    assert wd.select([2.0] * 4, since_command=0.0, timeout=0.1, action=action) == ([2.0] * 4, None)


# ----------------------------------------------------------------------------- observer pairing
class _Observer:
    def __init__(self, lockstep: bool, measured: bool = False):
        self.counts = dict(estimates=0, duplicates=0, held_commands=0, held_measured=0, gaps=0, rejected=0)
        self.calls, self.repeats, self.rejects, self.warnings = [], 0, [], []
        self.pairing = PoseCommandPairing(lockstep, self.estimate, self.repeat, self.reject, self.warnings.append,
                                          self.counts, command_memory=8, max_pending=3, measured=measured)
        self.measured_calls = []

    def estimate(self, k, y, omega, measured):
        self.calls.append((k, omega))
        self.measured_calls.append(measured)

    def repeat(self):
        self.repeats += 1

    def reject(self, reason, text):
        self.rejects.append(reason)

    def pose(self, k):
        self.pairing.on_pose(k, [0.0] * 6, lambda y: None)


def test_lockstep_pose_waits_for_the_command_held_before_it():
    o = _Observer(lockstep=True)
    o.pose(0)
    assert o.calls == [(0, None)]  # the first pose resets the observer
    o.pose(1)
    assert o.calls == [(0, None)]  # waits for command 0
    o.pairing.on_command(0, "w0")
    assert o.calls[-1] == (1, "w0")
    o.pose(1)
    assert o.repeats == 1 and o.counts["duplicates"] == 1
    o.pose(0)
    assert o.rejects == ["out_of_order"]
    o.pose(2)
    o.pose(2)  # the plant resends: command 1 was lost -> the newest older one
    assert o.calls[-1] == (2, "w0") and o.counts["held_commands"] == 1 and len(o.warnings) == 1


def test_lockstep_pose_k_waits_for_the_rotors_measured_speeds_stamped_k():
    o = _Observer(lockstep=True, measured=True)
    o.pose(0)
    assert o.measured_calls == [None]  # the reset needs neither
    o.pose(1)
    o.pairing.on_command(0, "w0")
    assert len(o.calls) == 1  # command 0 is there, measured 1 is not
    o.pairing.on_measured(0, "m0")  # (stamped 0: not the one pose 1 needs)
    assert len(o.calls) == 1
    o.pairing.on_measured(1, "m1")
    assert o.calls[-1] == (1, "w0") and o.measured_calls[-1] == "m1"
    o.pairing.on_measured(2, "m2")  # measured before the pose and its command: waits for both
    o.pose(2)
    assert len(o.calls) == 2
    o.pairing.on_command(1, "w1")
    assert o.calls[-1] == (2, "w1") and o.measured_calls[-1] == "m2"
    o.pose(3)
    o.pairing.on_command(2, "w2")
    o.pose(3)  # the plant resends: measured 3 was lost -> the newest older report
    assert o.calls[-1] == (3, "w2") and o.measured_calls[-1] == "m2" and o.counts["held_measured"] == 1


def test_without_measured_the_pairing_passes_none():
    o = _Observer(lockstep=True)
    o.pose(0)
    o.pose(1)
    o.pairing.on_measured(1, "m1")  # ignored for the pairing
    o.pairing.on_command(0, "w0")
    assert o.measured_calls == [None, None]


def test_lockstep_replayed_poses_are_estimated_in_order_and_a_backlog_is_bounded():
    o = _Observer(lockstep=True)
    o.pose(0)
    o.pose(1)
    o.pose(2)  # a bag delivers pose 2 before command 0
    o.pairing.on_command(1, "w1")
    assert o.calls == [(0, None)]
    o.pairing.on_command(0, "w0")
    assert o.calls == [(0, None), (1, "w0"), (2, "w1")]
    for k in (3, 4, 5, 6):  # no command arrives: at most max_pending wait
        o.pose(k)
    assert [k for k, _ in o.calls] == [0, 1, 2, 3] and o.counts["held_commands"] == 1


def test_realtime_pose_is_estimated_at_once_with_the_newest_older_command():
    o = _Observer(lockstep=False)
    o.pose(0)
    o.pairing.on_command(0, "w0")
    o.pose(2)  # pose 1 lost, command 1 not there
    assert o.calls == [(0, None), (2, "w0")]
    assert o.counts["gaps"] == 1 and o.counts["held_commands"] == 1 and not o.warnings  # routine in realtime


# ----------------------------------------------------------------------------- controller pairing
def test_recorder_and_player_schemas_are_their_node_local_parameters():
    from dataclasses import fields

    from quad_gpebo_control.bag.player_node import PlayerParams
    from quad_gpebo_control.bag.recorder_node import RecorderParams
    from quad_gpebo_control.params import node_local_specs

    for node, schema in (("recorder", RecorderParams), ("player", PlayerParams)):
        assert [f.name for f in fields(schema)] == [s.name for s in node_local_specs(node)]


def test_classify():
    assert (classify(3, None), classify(3, 2), classify(3, 3), classify(2, 3)) == (NEW, NEW, DUPLICATE, OLD)


def test_estimates_pair_by_step_and_go_stale_against_the_pose_time_base():
    counts = dict(stale_steps=0, stale_estimates=0)
    timeout = [0.05]
    s = EstimatePairing(period=0.01, timeout=lambda: timeout[0], counts=counts)
    assert s.odometry(0, "odom") is None and s.disturbance(0, "dist") == 0  # the pair is complete
    assert s.computed(0) and classify(0, s.last_k) == DUPLICATE and classify(1, s.last_k) == NEW
    assert not s.pose(5)  # 0.05 s: not more than the timeout
    assert s.pose(6) and counts["stale_steps"] == 1
    assert not s.pose(6)  # one hover per pose step
    assert s.disturbance(7, "d") is None and s.odometry(7, "o") == 7
    assert s.computed(7)
    s.pose(20)
    assert s.too_old(9) and counts["stale_estimates"] == 1 and not s.too_old(16)
    timeout[0] = 1.0  # estimate_timeout is changeable while running
    assert not s.too_old(9)


def test_a_step_already_answered_with_hover_is_not_sent_again():
    s = EstimatePairing(period=0.01, timeout=lambda: 0.0, counts=dict(stale_steps=0, stale_estimates=0))
    s.pose(0)
    assert s.pose(1)  # hover sent for step 1
    assert not s.computed(1) and s.computed(2)


class _Controller:
    """The controller node's side of EstimatePairing (sync.ControllerIO); the law returns omega = [y[0]] * 4."""

    def __init__(self, realtime=False, timeout=0.05):
        self.counts = dict(commands=0, duplicates=0, fallback_steps=0, stale_steps=0, stale_estimates=0, rejected=0)
        self.sent, self.repeats, self.rejects, self.errors, self.lines = [], 0, [], [], []
        log = SimpleNamespace(info=lambda t: self.lines.append(("info", t)),
                              warning=lambda t: self.lines.append(("warning", t)))
        self.sync = EstimatePairing(0.01, lambda: timeout, self.counts, io=self, log=log, hover=[5.0] * 4,
                                    realtime=realtime)

    def law(self, k, y, velocity, disturbance):
        return SimpleNamespace(omega=[y[0]] * 4)

    def send(self, k, omega, out):
        self.sent.append((k, omega[0], out is not None))

    def repeat(self):
        self.repeats += 1

    def reject(self, reason, text):
        self.rejects.append((reason, text))

    def error(self, text):
        self.errors.append(text)

    def count_step(self):
        self.counts["commands"] += 1

    def step(self, k, y0, dist=(0.0,) * 6):
        """Both estimates of step k, as the node hands them over (odometry first)."""
        s = self.sync
        for topic, value in (("estimate/odometry", ([y0] + [0.0] * 5, [0.0] * 6)), ("estimate/disturbance", dist)):
            if s.accept(k, topic) and (s.odometry(k, value) if topic.endswith("odometry")
                                       else s.disturbance(k, value)) is not None:
                s.compute(k)


def test_controller_sends_the_law_or_hover_and_answers_repeats():
    c = _Controller()
    c.step(0, 1.0)
    c.step(1, math.nan)  # a non-finite command: hover, counted, an error line
    c.step(1, 2.0)  # a repeat of step 1: the cached answer, once per pair
    c.step(0, 3.0)  # older: rejected (both estimates)
    assert c.sync.accept(2, "estimate/odometry") and c.sync.odometry(2, None) is None  # unusable odometry
    assert c.sync.accept(2, "estimate/disturbance") and c.sync.disturbance(2, [0.0] * 6) == 2
    c.sync.compute(2)
    assert c.sent == [(0, 1.0, True), (1, 5.0, False), (2, 5.0, False)]  # step 2: unusable odometry -> hover
    assert c.counts["fallback_steps"] == 2 and c.counts["commands"] == 3 and c.errors == [
        "non-finite rotor speeds at step 1: sending hover speed"]
    assert c.repeats == 1 and c.counts["duplicates"] == 1
    assert c.rejects == [("out_of_order", "estimate/odometry 0: already at 1"),
                         ("out_of_order", "estimate/disturbance 0: already at 1")]
    assert c.sync.yaw == 0.0  # the yaw of the last estimate the law used (step 0's)


def test_controller_hovers_on_stale_estimates_and_resumes():
    c = _Controller(realtime=True, timeout=0.05)
    c.step(0, 1.0)
    c.sync.on_pose(5)
    c.sync.on_pose(6)  # 0.06 s after the newest estimate: stale
    c.sync.on_pose(7)
    assert c.sent[1:] == [(6, 5.0, False), (7, 5.0, False)] and c.counts["stale_steps"] == 2
    assert c.lines == [("warning", "estimates stale at step 6 (newest: 0): hovering")]
    c.step(7, 2.0)  # the estimates of step 7 come back: already answered with hover, not sent again
    c.step(8, 3.0)
    assert c.sent[-1] == (8, 3.0, True) and len(c.sent) == 4
    assert c.lines[-1] == ("info", "estimates are back at step 7: control resumed")
    c.sync.on_pose(20)
    c.step(9, 4.0)  # a backlog 0.11 s behind the newest pose: dropped
    assert c.counts["stale_estimates"] == 1 and len(c.sent) == 5  # (pose 20 was answered with hover)


def test_no_rclpy_needed():
    code = ("import sys, quad_sim.stepping, quad_gpebo_control.ros.sync; "
            "sys.exit('rclpy' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0


def test_trace_writes_what_the_plant_integrated(tmp_path):
    import numpy as np

    from quad_sim.stepping import Trace

    tr = Trace(steps=2, state=[0.0] * 12, disturbance=[0.0] * 6)
    assert not tr.complete()
    tr.omega.append([1.0] * 4)
    tr.step([1.0] * 12, [0.5] * 6)
    tr.add_reference(1, [2.0] * 6)
    tr.add_reference(5, [9.0] * 6)  # beyond the run: ignored
    assert tr.complete()
    tr.write(tmp_path / "t.npz", rate=100.0, latency=[1e-3])
    z = np.load(tmp_path / "t.npz")
    assert z["t"].tolist() == [0.0, 0.01] and z["state"].shape == (2, 12) and z["disturbance"].shape == (2, 6)
    assert np.isnan(z["reference"][0]).all() and z["reference"][1].tolist() == [2.0] * 6
    assert z["omega"][0].tolist() == [1.0] * 4 and np.isnan(z["omega"][1]).all()
    assert z["latency"][0] == 1e-3 and np.isnan(z["latency"][1]) and float(z["rate"]) == 100.0
