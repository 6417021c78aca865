"""Isolation by construction (issue 22, item 5).

* two runs started at once without a domain lease one each (``ros.domains``) and give identical traces;
* a domain whose DDS ports someone holds without a lease is skipped;
* a lockstep node that sees a second publisher on an input it owns stops the run with one line naming the
  topic and both publishers.
"""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from quad_sim.launch import launch
from quad_gpebo_control.ros.domains import DOMAIN_COUNT, DOMAIN_FIRST, DomainLease, domain_ports

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"


def test_a_domain_whose_ports_are_bound_is_not_leased(tmp_path):
    key = "bound-port-test"
    # the key's first choice by the lock files alone (by ports, another test's run may hold it at this moment)
    with DomainLease(key, lease_dir=tmp_path, skip_busy=False) as lease:
        free = lease.domain_id
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        try:  # a participant started by hand on that domain binds its unicast ports (base + 10 + 2 i)
            sock.bind(("127.0.0.1", domain_ports(free)[10]))
        except OSError:
            pytest.skip("that port is taken already")
        with DomainLease(key, lease_dir=tmp_path) as lease:
            assert lease.domain_id != free
        with DomainLease(key, lease_dir=tmp_path, skip_busy=False) as lease:  # (the lock files alone)
            assert lease.domain_id == free
    finally:
        sock.close()


class _Lines:
    def __init__(self):
        self.lines: list[str] = []
        self.cond = threading.Condition()

    def write(self, text: str) -> None:
        with self.cond:
            self.lines += text.splitlines()
            self.cond.notify_all()

    def flush(self) -> None:
        pass

    def wait_for(self, text: str, timeout: float) -> None:
        with self.cond:
            assert self.cond.wait_for(lambda: any(text in line for line in self.lines), timeout), self.lines[-20:]


@pytest.mark.integration
def test_runs_started_at_once_lease_their_own_domains(monkeypatch, tmp_path):
    monkeypatch.delenv("ROS_DOMAIN_ID")  # as a user's shell: no domain chosen
    results: dict = {}

    def run(i: int) -> None:
        results[i] = launch(CONFIG, "gpebo", duration=2.0, quiet=True, timeout=120,
                            trace_path=tmp_path / f"trace{i}.npz")

    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(180)
    a, b = results[0], results[1]
    assert a.returncode == 0 and b.returncode == 0, (a.output[-20:], b.output[-20:])
    assert a.domain_id != b.domain_id and all(DOMAIN_FIRST <= r.domain_id < DOMAIN_FIRST + DOMAIN_COUNT
                                              for r in (a, b))
    for r in (a, b):
        c = r.report["counts"]
        assert r.report["steps"] == 2000 and c["rejected"] == 0 and c["republished"] == 0, c
    ta, tb = np.load(tmp_path / "trace0.npz"), np.load(tmp_path / "trace1.npz")
    for key in ("state", "reference"):
        assert np.array_equal(ta[key], tb[key], equal_nan=True), key


@pytest.mark.integration
def test_a_second_publisher_on_a_lockstep_input_stops_the_run_naming_both(ros_env):
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.signals import SignalHandlerOptions

    from quad_gpebo_control.ros.qos import loop_qos

    out = _Lines()
    result: dict = {}
    run = threading.Thread(target=lambda: result.update(res=launch(
        CONFIG, "gpebo", domain_id=ros_env.domain_id, duration=60.0, stream=out, timeout=120)))
    context = rclpy.Context()
    run.start()
    try:
        out.wait_for("all topics matched", 60)
        rclpy.init(context=context, domain_id=ros_env.domain_id, signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("intruder", context=context)
        node.create_publisher(PoseStamped, "/quad/pose", loop_qos())  # another run's plant, say
        started = time.monotonic()
        run.join(60)
        took = time.monotonic() - started
        node.destroy_node()
    finally:
        if context.ok():
            rclpy.shutdown(context=context)
        run.join(60)
    res = result["res"]
    assert res.returncode == 2 and res.failed == "observer", res.output[-20:]
    errors = [line for line in res.output if line.startswith("[observer] error:")]
    assert len(errors) == 1, res.output[-20:]
    line = errors[0]
    assert "lockstep input /quad/pose has 2 publishers: " in line and "/quad/plant (writer " in line \
        and "/intruder (writer " in line, line
    assert took < 10, took  # (checked every 0.2 s; discovery takes a moment)
    assert res.report is not None and res.report["steps"] < 60000
