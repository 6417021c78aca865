"""Start the plant, observer and controller as three processes (no ``ros2 launch`` needed), and supervise them.

:func:`launch` runs each node with ``sys.executable -m <module> --ros-args
--params-file CONFIG --params-file OVERRIDES -r __ns:=/quad [-p ...]`` in
:func:`~quad_gpebo_control.ros.dds.child_environment` (loopback DDS, one ROS
domain: given, else the environment's ``ROS_DOMAIN_ID``, else one leased machine-wide for this run
alone (:mod:`~quad_gpebo_control.ros.domains`: two runs at once never exchange a message) -- printed at
the start), streams their output line by line with a
``[plant]`` / ``[observer]`` / ``[controller]`` prefix, and waits:

* the plant gates the start (it waits until every loop topic is matched) and
  ends the run: when it exits 0 the others get SIGINT and ``launch`` returns 0;
* any node exiting otherwise ends the run with a non-zero code and an
  ``error: node 'NAME' exited with code C`` line;
* Ctrl-C (or SIGTERM to the launcher in :func:`~.commands.run_launch`) sends SIGINT to
  every child, then SIGTERM after 5 s, SIGKILL after 2 s more.

At the end a ``[launcher] summary: ...`` line (:mod:`.summary`) gives every node's report in
one place (also after Ctrl-C, when the plant's report is a partial one):
steps, wall time, cycles/s, the watchdog and real-time counters, the
rejected / fallback counts of the observer and controller, and the recorder's
messages with what it missed (published by the nodes minus written, per
topic; 0 in lockstep, where the recorder gates the plant).

Overrides (``scheme``, ``timing``, ``duration``, ``extra_params``) go into a
generated params file passed after the config (:mod:`.overrides`); node-local
parameters that are not part of the schemas (``use_sim_time``, ``trace_path``,
``wait_for_subscribers``, ``executor``) are passed with ``-p``; ``timing`` (node-local too) goes into the
file, as a config may set it.
"""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, TextIO

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import OBSERVER_KINDS, SCHEMES, TIMINGS
from quad_gpebo_control.ros import dds, shm
from quad_gpebo_control.ros.domains import DomainLease
from quad_gpebo_control.ros.lifecycle import REPORT_PREFIX, SUPERVISOR_VARIABLE
from quad_gpebo_control.ros.topics import DEFAULT_NAMESPACE
from .overrides import override_file, param_arg, split_extra
from .summary import missed_messages, recorder_verdict, summary_line

__all__ = ["LaunchResult", "RunInterrupted", "launch", "environment_domain", "observer_kind", "sigterm_interrupts",
           "NODE_MODULES", "RECORDER_MODULE", "FUSED_MODULE", "FUSED_NAME", "SUPERVISOR_VARIABLE"]

NODE_MODULES = {
    "plant": "quad_sim.ros.plant_node",
    "observer": "quad_gpebo_control.ros.observer_node",
    "controller": "quad_gpebo_control.ros.controller_node",
}


RECORDER_MODULE = "quad_gpebo_control.bag.recorder_node"

FUSED_MODULE = "quad_gpebo_control.ros.estimator_controller_node"
FUSED_NAME = "estimator_controller"  # the child that runs the observer and the controller in one process

SIGINT_WAIT = 5.0

SIGTERM_WAIT = 2.0



class RunInterrupted(KeyboardInterrupt):
    """A run through the nodes stopped by SIGINT / SIGTERM; :attr:`result` is its (partial) :class:`LaunchResult`,
    :attr:`partial` what the caller had gathered before (e.g. the finished schemes' metrics)."""

    def __init__(self, result: "LaunchResult", partial: Any = None):
        super().__init__(result.summary)
        self.result, self.partial = result, partial


@contextmanager
def sigterm_interrupts():
    """Within the block SIGTERM raises KeyboardInterrupt, as Ctrl-C does (main thread only; else a no-op).

    What ``timeout``, systemd or a CI runner send: the code that started nodes then stops them in its
    ``finally`` / ``except KeyboardInterrupt`` instead of dying and leaving them running.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(_signum, _frame):
        raise KeyboardInterrupt()

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@dataclass
class LaunchResult:
    """What a launch produced.

    Attributes
    ----------
    returncode : 0 when the plant finished its run normally.
    report : the plant's ``QUAD_GPEBO_REPORT`` (steps, wall time, cycles/s,
        latency, real-time counters), or None.
    failed : name of the node that ended the run abnormally (or ``timeout``,
        ``interrupted``), None on success.
    domain_id : the ROS domain used.
    returncodes : exit code of every process.
    output : every line printed by the children, prefixed.
    reports : every node's ``QUAD_GPEBO_REPORT`` by node name (the observer's, controller's and
        recorder's are printed when they are stopped).
    missed : per topic that lost any, messages the nodes published that the recorder did not write: ``{}``
        when it wrote them all; None without a recorder or without every node's report. A lockstep run
        (the recorder gates the plant) that ends with anything else fails (``failed='recorder'``, code 1).
    summary : the ``summary:`` line printed at the end.
    """

    returncode: int
    report: dict | None
    failed: str | None
    domain_id: int
    returncodes: dict[str, int | None] = field(default_factory=dict)
    output: list[str] = field(default_factory=list)
    reports: dict[str, dict] = field(default_factory=dict)
    missed: dict[str, int] | None = None
    summary: str = ""


def environment_domain(environ=os.environ) -> int | None:
    """``ROS_DOMAIN_ID`` from the environment; None when unset or empty (:func:`launch` then leases a domain)."""
    text = environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        raise ConfigError("ROS_DOMAIN_ID", f"got {text!r} from the environment; allowed: an integer in 0..232 "
                          "(or pass --domain-id)") from None


def observer_kind(scheme: str) -> str:
    """The observer kind a run uses: a scheme id of the study (:data:`~quad_gpebo_control.params.SCHEMES`,
    ``nftsm`` = ``none``) or an observer kind itself; ConfigError otherwise."""
    if scheme in SCHEMES:
        return SCHEMES[scheme]
    if scheme in OBSERVER_KINDS:
        return scheme
    raise ConfigError("kind", f"got {scheme!r}; allowed: {', '.join(repr(k) for k in OBSERVER_KINDS)}")


def _child_pythonpath(env: dict[str, str]) -> None:
    """Make ``-m quad_gpebo_control...`` importable in the child even without an installed package."""
    root = str(Path(__file__).resolve().parents[2])
    parts = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    if root not in parts:
        env["PYTHONPATH"] = os.pathsep.join([root] + parts)


class _Child:
    def __init__(self, name: str, argv: list[str], env: dict[str, str], sink: Callable[[str, str, bool], None]):
        self.name = name
        self.proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                     bufsize=1, start_new_session=True)
        self.threads = [threading.Thread(target=self._pump, args=(stream, stream is self.proc.stderr, sink),
                                         daemon=True)
                        for stream in (self.proc.stdout, self.proc.stderr)]
        for t in self.threads:
            t.start()

    def _pump(self, stream: TextIO, is_err: bool, sink) -> None:
        for line in stream:
            sink(self.name, line.rstrip("\n"), is_err)
        stream.close()

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def join_output(self, timeout: float = 2.0) -> None:
        for t in self.threads:
            t.join(timeout)


def _stop(children: list[_Child]) -> None:
    """SIGINT everyone still running, then SIGTERM, then SIGKILL (a second Ctrl-C skips a stage)."""
    for sig, wait in ((signal.SIGINT, SIGINT_WAIT), (signal.SIGTERM, SIGTERM_WAIT), (signal.SIGKILL, 5.0)):
        alive = [c for c in children if c.proc.poll() is None]
        if not alive:
            break
        for c in alive:
            c.signal(sig)
        deadline = time.monotonic() + wait
        try:
            for c in alive:
                try:
                    c.proc.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        except KeyboardInterrupt:
            continue
    for c in children:
        c.join_output()


def launch(config_path: str | Path, scheme: str, *, domain_id: int | None = None, timing: str = "lockstep",
           record: Any = None, extra_params: dict | None = None, log_prefix: bool = True,
           duration: float | None = None, trace_path: str | Path | None = None,
           node_params: dict | None = None, namespace: str = DEFAULT_NAMESPACE, timeout: float | None = None,
           ready_timeout: float = 60.0, stream: TextIO | None = None, quiet: bool = False,
           fused: bool = False) -> LaunchResult:
    """Run plant, observer (``kind = scheme``) and controller as processes until the plant finishes.

    Parameters
    ----------
    config_path : the scenario params file (e.g. ``config/paper.yaml``).
    scheme : observer kind, ``gpebo`` | ``eso`` | ``none`` (``nftsm`` is accepted for ``none``).
    domain_id : ROS domain (default: the environment's ``ROS_DOMAIN_ID``; when unset, a domain leased for this
        run alone, :class:`~quad_gpebo_control.ros.domains.DomainLease`, so runs at once never meet).
    timing : ``lockstep`` | ``realtime``.
    record : None/False (no bag); True or a dict (``output_dir``, ``storage``, any recorder parameter) to
        start ``quad_gpebo_control.bag.recorder_node`` (if that module exists), or a callable
        ``record(env, namespace, scheme) -> argv`` giving the recorder's command line.
    extra_params : schema parameter overrides, ``{'plant': {'duration': 10.0}, 'all': {...}}``
        (dotted names), written to the overrides params file.
    node_params : node-local ``-p`` parameters per node (same keys), e.g. ``{'plant': {'executor': 'single'}}``.
    duration : shortcut for ``extra_params={'plant': {'duration': ...}}``.
    trace_path : the plant writes its ``.npz`` trace there (see :mod:`quad_sim.ros.plant_node`).
    timeout : wall-clock limit for the whole run (None: none).
    ready_timeout : the plant must report "all topics matched" within this many seconds.
    stream : where the prefixed child output goes (default: a child's stdout to ``sys.stdout``, its
        stderr -- where ROS logs go -- and the launcher's errors to ``sys.stderr``); ``quiet`` drops it.
    log_prefix : prefix each line with ``[node]``.
    fused : the observer and the controller in one process (``estimator_controller_node``, child
        ``estimator_controller``; its two reports are filed under ``observer`` and ``controller``).
    """
    if timing not in TIMINGS:
        raise ConfigError("timing", f"got {timing!r}; allowed: {', '.join(repr(t) for t in TIMINGS)}")
    scheme = observer_kind(scheme)
    config_path = Path(config_path)
    if not config_path.is_file():
        raise ConfigError("params_file", f"cannot read {config_path}")
    lease = None
    if domain_id is not None:
        source = "--domain-id"
    elif environment_domain() is not None:
        domain_id, source = environment_domain(), "ROS_DOMAIN_ID"
    else:  # isolation by construction: a domain no other run on this machine uses (ros.domains)
        lease = DomainLease(f"launch:{os.getpid()}:{time.monotonic_ns()}")
        domain_id = lease.domain_id
        source = "leased for this run, ROS_DOMAIN_ID unset; set it to join the run from other tools"
    try:
        return _launch(config_path, scheme, domain_id, source, timing=timing, record=record,
                       extra_params=extra_params, log_prefix=log_prefix, duration=duration, trace_path=trace_path,
                       node_params=node_params, namespace=namespace, timeout=timeout, ready_timeout=ready_timeout,
                       stream=stream, quiet=quiet, fused=fused)
    finally:
        if lease is not None:
            lease.release()


def _launch(config_path: Path, scheme: str, domain_id: int, source: str, *, timing: str, record: Any,
            extra_params: dict | None, log_prefix: bool, duration: float | None, trace_path: str | Path | None,
            node_params: dict | None, namespace: str, timeout: float | None, ready_timeout: float,
            stream: TextIO | None, quiet: bool, fused: bool) -> LaunchResult:
    env = dds.child_environment(domain_id)
    env[SUPERVISOR_VARIABLE] = str(os.getpid())  # each node gets SIGTERM if we die (lifecycle.die_with_supervisor)
    if not quiet:
        print(f"launch: ROS domain {domain_id} ({source})", file=stream or sys.stderr, flush=True)
    _child_pythonpath(env)

    sections = split_extra(extra_params, NODE_MODULES)
    sections["observer"] = {**sections["observer"], "kind": scheme}
    for node in ("plant", "observer", "controller"):  # in the file: a config may set the plant's (see .overrides)
        sections[node] = {**sections[node], "timing": timing}
    if duration is not None:
        sections["plant"]["duration"] = float(duration)
    local = split_extra(node_params, NODE_MODULES)
    if timing == "lockstep":
        for node in ("observer", "controller"):
            local[node].setdefault("use_sim_time", True)
    if trace_path is not None:
        local["plant"]["trace_path"] = str(trace_path)

    lines: list[str] = []
    reports: dict[str, dict] = {}
    ready = threading.Event()
    lock = threading.Lock()

    def sink(name: str, line: str, is_err: bool) -> None:
        if line.startswith(REPORT_PREFIX):
            try:
                report = json.loads(line[len(REPORT_PREFIX):])
            except json.JSONDecodeError:
                report = None
            if isinstance(report, dict):  # (the fused child prints its observer's and its controller's)
                reports[report.get("node", name) if name == FUSED_NAME else name] = report
        if name == "plant" and "all topics matched" in line:
            # the shared memory each child owns (see the finally below), before anyone can see the line
            # and act on it (a test that kills a node at once)
            segments.update({c.name: shm.owned_segments(c.proc.pid) for c in children})
            ready.set()
        text = f"[{name}] {line}" if log_prefix else line
        with lock:
            lines.append(text)
            if not quiet:
                print(text, file=stream or (sys.stderr if is_err else sys.stdout), flush=True)

    children: list[_Child] = []
    segments: dict[str, set[str]] = {}  # Fast DDS shared memory each child owns, taken when the run starts
    failed: str | None = None
    code = 0
    with tempfile.TemporaryDirectory(prefix="quad_gpebo_launch_") as tmp:
        overrides = override_file(Path(tmp), namespace, sections)
        recorder_argv = _recorder_argv(record, env, namespace, scheme)
        # every answer of step 0 reaches its readers (gate.InputGate): the observer's estimates the
        # controller, the controller's commands the plant and the observer (+ the recorder each)
        readers = int(recorder_argv is not None)
        if fused:  # the pose waits until the commands reach the plant (+ the recorder); nothing else is gated
            local["observer"].setdefault("wait_for_subscribers", 1 + readers)
            local["controller"].setdefault("wait_for_subscribers", 0)
        else:
            local["observer"].setdefault("wait_for_subscribers", 1 + readers)
            local["controller"].setdefault("wait_for_subscribers", 2 + readers)
        if recorder_argv is not None:  # the observer (+ the controller in realtime) and the recorder
            local["plant"].setdefault("wait_for_subscribers", 2 if timing == "lockstep" or fused else 3)
            if timing == "lockstep" and not callable(record):  # lossless: the recorder gates the plant
                recorder_argv += ["-p", "ack:=true"]
                local["plant"].setdefault("wait_for_recorder", True)

        def argv(node: str) -> list[str]:
            out = [sys.executable, "-m", NODE_MODULES[node], "--ros-args", "--params-file", str(config_path),
                   "--params-file", str(overrides), "-r", f"__ns:={namespace}"]
            for name, value in local[node].items():
                out += ["-p", param_arg(name, value)]
            return out

        def fused_argv() -> list[str]:  # node-local values per node: a params file (a -p would set both)
            own = override_file(Path(tmp), namespace, {n: local[n] for n in ("observer", "controller")},
                                name="fused.yaml")
            return [sys.executable, "-m", FUSED_MODULE, "--ros-args", "--params-file", str(config_path),
                    "--params-file", str(overrides), "--params-file", str(own), "-r", f"__ns:={namespace}"]

        start = time.monotonic()
        try:
            if recorder_argv is not None:
                children.append(_Child("recorder", recorder_argv, env, sink))
            if fused:
                children.append(_Child(FUSED_NAME, fused_argv(), env, sink))
            for node in ("plant",) if fused else ("observer", "controller", "plant"):
                children.append(_Child(node, argv(node), env, sink))
            plant = children[-1]
            while True:
                if plant.proc.poll() is not None:
                    rc = plant.proc.returncode
                    if rc != 0:
                        failed, code = "plant", rc
                    break
                dead = [c for c in children if c is not plant and c.proc.poll() is not None]
                if dead:
                    failed, code = dead[0].name, dead[0].proc.returncode or 1
                    break
                now = time.monotonic()
                if not ready.is_set() and now - start > ready_timeout:
                    failed, code = "timeout", 1
                    sink("launcher", f"error: the plant did not start within {ready_timeout:g} s", True)
                    break
                if timeout is not None and now - start > timeout:
                    failed, code = "timeout", 1
                    sink("launcher", f"error: run exceeded {timeout:g} s", True)
                    break
                time.sleep(0.05)
        except KeyboardInterrupt:
            failed, code = "interrupted", 130
        finally:
            # stop the loop nodes first, the recorder last (it drains and closes its bag)
            _stop([c for c in children if c.name != "recorder"])
            _stop([c for c in children if c.name == "recorder"])
            # a child killed by a signal (SIGKILL from outside, or our last resort) left its Fast DDS
            # segments in /dev/shm: remove those it owned, and only if no live participant took them over
            for c in children:
                if (c.proc.returncode or 0) < 0:
                    shm.remove_orphaned(segments.get(c.name, ()))
    if failed in NODE_MODULES or failed in ("recorder", FUSED_NAME):
        sink("launcher", f"error: node '{failed}' exited with code {code}", True)
    missed = missed_messages(reports, NODE_MODULES)
    if recorder_argv is not None and failed is None:  # the recorder's count is a verdict
        lossless = timing == "lockstep" and not callable(record)  # the recorder gated the plant
        verdict = recorder_verdict(missed, lossless)
        if verdict is not None:
            sink("launcher", verdict, True)
            if lossless:
                failed, code = "recorder", 1
    summary = summary_line(reports, missed, failed)
    sink("launcher", summary, False)
    return LaunchResult(returncode=code, report=reports.get("plant"), failed=failed, domain_id=domain_id,
                        returncodes={c.name: c.proc.returncode for c in children}, output=lines,
                        reports=dict(reports), missed=missed, summary=summary)


def _recorder_argv(record: Any, env: dict[str, str], namespace: str, scheme: str) -> list[str] | None:
    if not record:
        return None
    if callable(record):
        return list(record(env, namespace, scheme))
    if importlib.util.find_spec(RECORDER_MODULE) is None:
        raise ConfigError("record", f"{RECORDER_MODULE} is not available")
    # gate the recorder's pose subscription: the plant then starts only once the recorder is matched
    # a deep reader queue and a long drain: on a busy machine the recorder may fall seconds behind
    params = {"scheme": scheme, "gate_topic": "pose", "depth": 20000, "drain_timeout": 30.0,
              **(record if isinstance(record, dict) else {})}
    out = [sys.executable, "-m", RECORDER_MODULE, "--ros-args", "-r", f"__ns:={namespace}"]
    for name, value in params.items():
        out += ["-p", param_arg(name, value)]
    return out

