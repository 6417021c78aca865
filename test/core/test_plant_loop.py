"""The plant node's run (quad_sim/plant_loop.py) with a fake node, a fake vehicle and a fake clock: no ROS."""

from __future__ import annotations

import math
import time as real_time
from types import SimpleNamespace

import pytest

import quad_sim.plant_loop as plant_loop
from quad_gpebo_control.errors import DivergedError
from quad_gpebo_control.ros.gate import AckGate
from quad_sim.plant_loop import RESEND_AFTER, PlantLoop, percentiles
from quad_sim.stepping import COUNTS


class Clock:
    """monotonic / perf_counter: advanced only by the fake spinner."""

    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class Vehicle:
    """x_{k+1} = x_k + omega[0] on every state (so the state tells which commands were integrated)."""

    def __init__(self, hover: float = 5.0):
        self.state = [0.0] * 12
        self.body = SimpleNamespace(hover_speed=lambda: hover)

    def step(self, omega):
        self.state = [x + omega[0] for x in self.state]

    def lumped_disturbance(self):
        return [self.state[0]] * 6


class Node:
    """The node's side (PlantIO) and its spinner: ``answer(loop, k)`` plays the controller during a spin."""

    def __init__(self, clock: Clock, answer=None, gone: bool = False):
        self.clock, self.answer, self.gone = clock, answer, gone
        self.poses, self.rest, self.republished, self.warnings, self.done = [], [], 0, [], False
        self.loop: PlantLoop | None = None

    # PlantIO
    def publish_pose(self, k, state):
        self.poses.append(k)

    def publish_rest(self, k, state, eta):
        self.rest.append((k, eta[0]))

    def republish(self):
        self.republished += 1

    def refresh_diagnostics(self):
        pass

    def warn(self, text):
        self.warnings.append(text)

    # Spinner
    def spin(self, seconds):
        self.clock.now += seconds
        if self.answer is not None and not self.done:
            self.answer(self.loop, self.loop.sched.k)

    def spin_once(self, seconds):
        self.spin(min(seconds, 0.001))

    def spin_until(self, done, seconds):
        return done()

    def finish(self):
        self.done = True

    def running(self):
        return True


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(plant_loop, "time", SimpleNamespace(monotonic=c, perf_counter=c,
                                                            process_time=real_time.process_time))
    return c


def _loop(node, steps=3, lockstep=True, gate=False, trace=False, action="hold", timeout=0.1, rate=100.0,
          resend_after=RESEND_AFTER):
    counts = dict.fromkeys(COUNTS, 0)
    wd = SimpleNamespace(timeout=timeout, action=action)
    node.gate = AckGate(lambda: 0 if node.gone else 1) if gate else None
    loop = PlantLoop(Vehicle(), rate, steps, lockstep, node.gate, lambda: wd, counts, node, Log(), trace,
                     resend_after)
    node.loop, loop.spinner = loop, node
    return loop


def test_lockstep_integrates_each_step_with_its_own_command(clock):
    node = Node(clock, answer=lambda loop, k: loop.on_command(k, [float(k + 1)] * 4))
    loop = _loop(node, steps=3, trace=True)
    loop.run()
    assert node.poses == [0, 1, 2, 3] and node.done
    assert loop.plant.state[0] == 1.0 + 2.0 + 3.0  # commands 1, 2, 3 in that order, each once
    assert loop.trace.omega == [[1.0] * 4, [2.0] * 4, [3.0] * 4] and len(loop.trace.states) == 4
    assert len(loop.latency) == 3 and loop.latency[0] == pytest.approx(0.1)  # one spin slice per step
    rep = loop.report(rejected_by_reason={}, published={})
    assert (rep["node"], rep["timing"], rep["steps"], rep["counts"]["steps"]) == ("plant", "lockstep", 3, 3)
    assert rep["wall_s"] == pytest.approx(0.3) and rep["cycles_per_s"] == pytest.approx(10.0)
    assert list(rep)[-2:] == ["rejected_by_reason", "published"] and "lateness_ms" not in rep
    assert loop.done_line(rep).startswith("done: 3 steps in 0.30 s wall, 10 cycles/s; pose->rotor_speeds latency "
                                          "p50 100.000 ms")


@pytest.mark.parametrize("resend_after", [RESEND_AFTER, 2.5])
def test_lockstep_resends_the_pose_after_resend_after_without_a_command(clock, resend_after):
    answers = iter([None] * int(resend_after / 0.1 + 1))

    def answer(loop, k):  # silent for just over resend_after, then answers
        if next(answers, "go") == "go":
            loop.on_command(k, [1.0] * 4)

    node = Node(clock, answer)
    loop = _loop(node, steps=1, resend_after=resend_after)
    start = clock()
    loop.run()
    assert node.republished == 1 and loop.counts["republished"] == 1 and len(node.warnings) == 1
    assert node.warnings[0] == f"no rotor_speeds for step 0 after {resend_after:g} s: publishing its pose again"
    assert clock() - start == pytest.approx(resend_after + 0.2, abs=0.15)  # answered a slice after the resend


def test_lockstep_waits_for_the_recorder_and_stops_waiting_when_it_is_gone(clock):
    node = Node(clock, answer=lambda loop, k: loop.on_command(k, [1.0] * 4))
    loop = _loop(node, steps=2, gate=True)
    loop.publish_step()
    loop.on_command(0, [1.0] * 4)
    assert loop.sched.k == 0 and loop.counts["recorder_waits"] == 1  # held for the recorder's ack of step 0
    loop.on_release()
    assert loop.sched.k == 0  # not acknowledged: still held
    node.gate.on_ack(0)
    loop.on_release()
    assert loop.sched.k == 1
    node.gone = True  # the recorder dies with step 1 held
    loop.run_lockstep()
    assert loop.sched.k == 2 and loop.counts["recorder_lost"] == 1 and loop.sched.gate is None
    assert loop.log.lines == [("warning", "the recorder's recorder/ack publisher is gone at step 1: no longer "
                                          "waiting for it")]
    loop.stopped()  # (the clocks of a run that was never started: wall 0)
    assert "steps held by the gate 2" in loop.done_line(dict(loop.report(), wall_s=1.0, cycles_per_s=2.0))


def test_a_diverging_vehicle_ends_the_run_from_the_loop_not_the_callback(clock):
    node = Node(clock, answer=lambda loop, k: loop.on_command(k, [math.inf] * 4))
    loop = _loop(node, steps=5)
    with pytest.raises(DivergedError, match="diverged at step 1 .t = 0.01 s."):
        loop.run()
    assert node.done and loop.sched.finished and node.poses == [0]


def test_realtime_ticks_on_the_clock_and_the_watchdog_takes_over(clock):
    def answer(loop, k):  # the controller answers steps 0..2, then falls silent
        if k <= 2 and loop.sched.cmd_k < k:
            loop.on_command(k, [2.0] * 4)

    node = Node(clock, answer)
    loop = _loop(node, steps=20, lockstep=False, action="hover", timeout=0.05)
    loop.run()
    c = loop.counts
    assert node.poses == list(range(21)) and c["missing"] == 17  # commands 3..19 never came
    assert c["watchdog_ticks"] > 0 and c["stale_ticks"] == c["missing"]
    assert loop.log.lines[0] == ("warning", "watchdog: no fresh command for 0.05 s at step 8: hover")
    # steps 0..2 with 2.0, 3..7 holding 2.0 (within the timeout), then hover 5.0
    assert loop.plant.state[0] == pytest.approx(2.0 * 8 + 5.0 * 12)
    rep = loop.report()
    assert rep["timing"] == "realtime" and set(rep["lateness_ms"]) == {"p50", "p99", "max"}


def test_stopped_before_the_start_reports_zero_steps(clock):
    loop = _loop(Node(clock), steps=4, lockstep=False)
    loop.stopped()
    rep = loop.report()
    assert rep["steps"] == 0 and rep["wall_s"] == 0.0 and math.isnan(rep["cycles_per_s"])
    assert loop.counts["missing"] == 0
    assert loop.interrupted_line("SIGINT").startswith("SIGINT: interrupted at step 0 of 4 (0 s of 0.04 s simulated, "
                                                      "0.00 s wall)")


def test_percentiles_are_in_ms_and_nan_without_values():
    assert percentiles([0.001, 0.002, 0.003]) == {"p50": 2.0, "p99": pytest.approx(2.98), "max": 3.0}
    assert all(math.isnan(v) for v in percentiles([]).values())
