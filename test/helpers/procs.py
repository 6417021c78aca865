"""Process helpers shared by the tests (imported as ``helpers.procs``; test/ is on sys.path via conftest.py)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager


def stop_process(proc: subprocess.Popen, timeout: float = 5.0) -> None:
    """SIGTERM ``proc`` if it still runs; SIGKILL it if it has not ended after ``timeout`` s."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextmanager
def node_and_probe(module: str, ros_env, cwd, probe_name: str, *ros_args: str):
    """Start ``python -m module --ros-args *ros_args`` and an rclpy node ``probe_name`` in this process (own
    context, the test's domain). Yields ``(proc, probe, context)``; while it runs, the lines the process wrote
    so far are ``proc.lines`` (stdout and stderr); on exit the probe is destroyed and the process is stopped
    with SIGINT, its combined output left in ``proc.output``."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    argv = [sys.executable, "-m", module, "--ros-args", *ros_args]
    proc = subprocess.Popen(argv, env=ros_env.env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    proc.lines = []
    reader = threading.Thread(target=lambda: proc.lines.extend(proc.stdout), daemon=True)
    reader.start()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_env.domain_id, signal_handler_options=SignalHandlerOptions.NO)
    probe = rclpy.create_node(probe_name, context=context)
    try:
        yield proc, probe, context
    finally:
        probe.destroy_node()
        rclpy.shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        finally:
            reader.join(timeout=5)
            proc.output = "".join(proc.lines)

def spin_until(node, done, timeout: float = 10.0) -> bool:
    """Spin ``node`` (a single-threaded executor of its context) until ``done()`` or ``timeout`` s; ``done()``."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=min(0.05, max(0.0, deadline - time.monotonic())))
    ex.remove_node(node)
    return done()
