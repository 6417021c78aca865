"""Start the plant, observer and controller as three processes (no ``ros2 launch`` needed).

    python -m quad_gpebo_control.ros.launcher [config.yaml] --scheme gpebo [--timing realtime]

:func:`launch` runs each node with ``sys.executable -m <module> --ros-args
--params-file CONFIG --params-file OVERRIDES -r __ns:=/quad [-p ...]`` in
:func:`~quad_gpebo_control.ros.dds.child_environment` (loopback DDS, one ROS
domain: given, else the environment's ``ROS_DOMAIN_ID``, 0 when unset -- the ROS
convention -- printed at the start), streams their output line by line with a
``[plant]`` / ``[observer]`` / ``[controller]`` prefix, and waits:

* the plant gates the start (it waits until every loop topic is matched) and
  ends the run: when it exits 0 the others get SIGINT and ``launch`` returns 0;
* any node exiting otherwise ends the run with a non-zero code and an
  ``error: node 'NAME' exited with code C`` line;
* Ctrl-C (or SIGTERM to the launcher in :func:`run_launch`) sends SIGINT to
  every child, then SIGTERM after 5 s, SIGKILL after 2 s more.

At the end a ``[launcher] summary: ...`` line gives every node's report in
one place (also after Ctrl-C, when the plant's report is a partial one):
steps, wall time, cycles/s, the watchdog and real-time counters, the
rejected / fallback counts of the observer and controller, and the recorder's
messages with what it missed (published by the nodes minus written, per
topic; 0 in lockstep, where the recorder gates the plant).

Overrides (``scheme``, ``timing``, ``duration``, ``extra_params``) go into a
generated params file passed *after* the config, with sections named by the
nodes' full names (``/quad/plant``...): a ROS ``-p name:=value`` would lose
against a node-specific section of the config (rcl applies ``-p`` as a
``/**`` entry, and later node entries win). Node-local parameters that are
not part of the schemas (``use_sim_time``, ``timing`` of the observer and
controller, ``trace_path``, ``wait_for_subscribers``, ``executor``) are
passed with ``-p``.

Evaluation without bags (:func:`run_via_nodes`): the plant writes a trace
(``trace_path``: true state per step and the ``reference`` messages it
received, see :mod:`quad_gpebo_control.ros.plant_node`), from which the tracking metrics
are computed exactly as the offline runner does.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, TextIO

import yaml

from quad_gpebo_control.errors import ConfigError

from . import dds, shm
from .node_params import REPORT_PREFIX
from .topics import DEFAULT_NAMESPACE

__all__ = ["LaunchResult", "launch", "run_via_nodes", "bench_nodes", "add_launch_arguments", "run_launch",
           "main_launch", "environment_domain", "NODE_MODULES", "REPORT_PREFIX", "SCHEME_KINDS"]

NODE_MODULES = {
    "plant": "quad_gpebo_control.ros.plant_node",
    "observer": "quad_gpebo_control.ros.observer_node",
    "controller": "quad_gpebo_control.ros.controller_node",
}
RECORDER_MODULE = "quad_gpebo_control.bag.recorder_node"
SIGINT_WAIT = 5.0
SIGTERM_WAIT = 2.0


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
    missed : per topic, messages the nodes published that the recorder did not write (empty
        without a recorder or without every node's report).
    summary : the ``summary:`` line printed at the end.
    """

    returncode: int
    report: dict | None
    failed: str | None
    domain_id: int
    returncodes: dict[str, int | None] = field(default_factory=dict)
    output: list[str] = field(default_factory=list)
    reports: dict[str, dict] = field(default_factory=dict)
    missed: dict[str, int] = field(default_factory=dict)
    summary: str = ""


def _yaml_value(value: Any) -> Any:
    if isinstance(value, tuple):
        return list(value)
    return value


def _param_arg(name: str, value: Any) -> str:
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (list, tuple)):
        text = "[" + ",".join(repr(v) if not isinstance(v, str) else v for v in value) + "]"
    else:
        text = repr(value) if isinstance(value, float) else str(value)
    return f"{name}:={text}"


def environment_domain(environ=os.environ) -> int:
    """The ROS convention: ``ROS_DOMAIN_ID`` from the environment, 0 when unset or empty."""
    text = environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    try:
        return int(text)
    except ValueError:
        raise ConfigError("ROS_DOMAIN_ID", f"got {text!r} from the environment; allowed: an integer in 0..232 "
                          "(or pass --domain-id)") from None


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


def _override_file(directory: Path, namespace: str, sections: dict[str, dict[str, Any]]) -> Path:
    doc = {}
    for node, values in sections.items():
        if values:
            doc[f"{namespace.rstrip('/')}/{node}"] = {"ros__parameters": _nest(values)}
    path = directory / "overrides.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False) if doc else "{}\n")
    return path


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, value in flat.items():
        parts = name.split(".")
        d = out
        for part in parts[:-1]:
            d = d.setdefault(part, {})
        d[parts[-1]] = _yaml_value(value)
    return out


def _split_extra(extra_params: dict | None) -> dict[str, dict[str, Any]]:
    """``{'plant': {...}, 'observer': {...}, 'controller': {...}, 'all': {...}}`` -> per node."""
    per = {n: {} for n in NODE_MODULES}
    for key, values in (extra_params or {}).items():
        targets = list(NODE_MODULES) if key in ("all", "*", "/**") else [key]
        for t in targets:
            if t not in per:
                raise ConfigError("extra_params", f"unknown node {t!r}; allowed: plant, observer, controller, all")
            per[t].update(values)
    return per


def launch(config_path: str | Path, scheme: str, *, domain_id: int | None = None, timing: str = "lockstep",
           record: Any = None, extra_params: dict | None = None, log_prefix: bool = True,
           duration: float | None = None, trace_path: str | Path | None = None,
           node_params: dict | None = None, namespace: str = DEFAULT_NAMESPACE, timeout: float | None = None,
           ready_timeout: float = 60.0, stream: TextIO | None = None, quiet: bool = False) -> LaunchResult:
    """Run plant, observer (``kind = scheme``) and controller as processes until the plant finishes.

    Parameters
    ----------
    config_path : the scenario params file (e.g. ``config/paper.yaml``).
    scheme : observer kind, ``gpebo`` | ``eso`` | ``none`` (``nftsm`` is accepted for ``none``).
    domain_id : ROS domain (default: the environment's ``ROS_DOMAIN_ID``, 0 when unset).
    timing : ``lockstep`` | ``realtime``.
    record : None/False (no bag); True or a dict (``output_dir``, ``storage``, any recorder parameter) to
        start ``quad_gpebo_control.bag.recorder_node`` (if that module exists), or a callable
        ``record(env, namespace, scheme) -> argv`` giving the recorder's command line.
    extra_params : schema parameter overrides, ``{'plant': {'duration': 10.0}, 'all': {...}}``
        (dotted names), written to the overrides params file.
    node_params : node-local ``-p`` parameters per node (same keys), e.g. ``{'plant': {'executor': 'single'}}``.
    duration : shortcut for ``extra_params={'plant': {'duration': ...}}``.
    trace_path : the plant writes its ``.npz`` trace there (see :mod:`quad_gpebo_control.ros.plant_node`).
    timeout : wall-clock limit for the whole run (None: none).
    ready_timeout : the plant must report "all topics matched" within this many seconds.
    stream : where the prefixed child output goes (default: a child's stdout to ``sys.stdout``, its
        stderr -- where ROS logs go -- and the launcher's errors to ``sys.stderr``); ``quiet`` drops it.
    log_prefix : prefix each line with ``[node]``.
    """
    if timing not in ("lockstep", "realtime"):
        raise ConfigError("timing", f"got {timing!r}; allowed: 'lockstep', 'realtime'")
    if scheme not in SCHEME_KINDS:
        raise ConfigError("kind", f"got {scheme!r}; allowed: 'gpebo', 'eso', 'none'")
    scheme = SCHEME_KINDS[scheme]
    config_path = Path(config_path)
    if not config_path.is_file():
        raise ConfigError("params_file", f"cannot read {config_path}")
    source = "--domain-id" if domain_id is not None else (
        "ROS_DOMAIN_ID" if os.environ.get("ROS_DOMAIN_ID", "").strip() else "default, ROS_DOMAIN_ID unset")
    domain_id = environment_domain() if domain_id is None else domain_id
    env = dds.child_environment(domain_id)
    if not quiet:
        print(f"launch: ROS domain {domain_id} ({source})", file=stream or sys.stderr, flush=True)
    _child_pythonpath(env)

    sections = _split_extra(extra_params)
    sections["observer"] = {**sections["observer"], "kind": scheme}
    sections["plant"] = {**sections["plant"], "timing": timing}
    if duration is not None:
        sections["plant"]["duration"] = float(duration)
    local = _split_extra(node_params)
    for node in ("observer", "controller"):
        local[node] = {"timing": timing, **local[node]}
        if timing == "lockstep":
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
                reports[name] = json.loads(line[len(REPORT_PREFIX):])
            except json.JSONDecodeError:
                pass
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
        overrides = _override_file(Path(tmp), namespace, sections)
        recorder_argv = _recorder_argv(record, env, namespace, scheme)
        # every answer of step 0 reaches its readers (node_params.InputGate): the observer's estimates the
        # controller, the controller's commands the plant and the observer (+ the recorder each)
        readers = int(recorder_argv is not None)
        local["observer"].setdefault("wait_for_subscribers", 1 + readers)
        local["controller"].setdefault("wait_for_subscribers", 2 + readers)
        if recorder_argv is not None:  # the observer (+ the controller in realtime) and the recorder
            local["plant"].setdefault("wait_for_subscribers", 2 if timing == "lockstep" else 3)
            if timing == "lockstep" and not callable(record):  # lossless: the recorder gates the plant
                recorder_argv += ["-p", "ack:=true"]
                local["plant"].setdefault("wait_for_recorder", True)

        def argv(node: str) -> list[str]:
            out = [sys.executable, "-m", NODE_MODULES[node], "--ros-args", "--params-file", str(config_path),
                   "--params-file", str(overrides), "-r", f"__ns:={namespace}"]
            for name, value in local[node].items():
                out += ["-p", _param_arg(name, value)]
            return out

        start = time.monotonic()
        try:
            if recorder_argv is not None:
                children.append(_Child("recorder", recorder_argv, env, sink))
            for node in ("observer", "controller", "plant"):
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
    if failed in NODE_MODULES or failed == "recorder":
        sink("launcher", f"error: node '{failed}' exited with code {code}", True)
    missed = _missed(reports)
    summary = _summary(reports, missed, failed)
    sink("launcher", summary, False)
    return LaunchResult(returncode=code, report=reports.get("plant"), failed=failed, domain_id=domain_id,
                        returncodes={c.name: c.proc.returncode for c in children}, output=lines,
                        reports=dict(reports), missed=missed, summary=summary)


def _missed(reports: dict[str, dict]) -> dict[str, int]:
    """Per recorded topic: published by the loop nodes minus written by the recorder (diagnostics excluded:
    each node publishes a last one as it stops)."""
    rec = reports.get("recorder")
    if rec is None or any(n not in reports for n in NODE_MODULES):
        return {}
    published: dict[str, int] = {}
    for node in NODE_MODULES:
        for topic, n in reports[node].get("published", {}).items():
            published[topic] = published.get(topic, 0) + n
    return {topic: max(0, published.get(topic, 0) - n) for topic, n in sorted(rec.get("counts", {}).items())
            if not topic.endswith("/diagnostics")}


def _summary(reports: dict[str, dict], missed: dict[str, int], failed: str | None) -> str:
    """One line with every node's report (see the module docstring)."""
    parts = []
    plant = reports.get("plant")
    if plant is not None:
        c = plant.get("counts", {})
        head = (f"plant {plant.get('steps')} steps in {plant.get('wall_s', math.nan):.2f} s wall "
                f"({plant.get('cycles_per_s', math.nan):.0f} cycles/s)")
        if plant.get("stopped_by"):
            head += f", stopped by {plant['stopped_by']}"
        parts.append(head + f"; watchdog ticks {c.get('watchdog_ticks', 0)}, missed deadlines "
                     f"{c.get('missed_deadlines', 0)}, late {c.get('late', 0)}, missing {c.get('missing', 0)}, "
                     f"rejected {c.get('rejected', 0)}, republished {c.get('republished', 0)}")
    else:
        parts.append("plant: no report")
    obs = reports.get("observer")
    if obs is not None:
        c = obs.get("counts", {})
        parts.append(f"observer {c.get('estimates', 0)} estimates, rejected {c.get('rejected', 0)}, "
                     f"held commands {c.get('held_commands', 0)}")
    ctl = reports.get("controller")
    if ctl is not None:
        c = ctl.get("counts", {})
        parts.append(f"controller {c.get('commands', 0)} commands, rejected {c.get('rejected', 0)}, "
                     f"fallback steps {c.get('fallback_steps', 0)}, stale steps {c.get('stale_steps', 0)}")
    rec = reports.get("recorder")
    if rec is not None:
        if not missed:
            lost = "? (a node's report is missing)"
        else:
            lost = str(sum(missed.values()))
            detail = ", ".join(f"{t} {n}" for t, n in missed.items() if n)
            lost += f" ({detail})" if detail else ""
        parts.append(f"recorder {rec.get('messages', 0)} messages, missed {lost}")
    return "summary: " + "; ".join(parts) + (f" [{failed}]" if failed else "")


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
        out += ["-p", _param_arg(name, value)]
    return out


# --------------------------------------------------------------------------
# Evaluation and benchmark
# --------------------------------------------------------------------------

# scheme ids of the offline runner (quad_gpebo_control.experiment.SCHEMES) -> observer kind
SCHEME_KINDS = {"nftsm": "none", "gpebo": "gpebo", "eso": "eso", "none": "none"}


def _metrics_from_trace(path: Path) -> dict:
    """What ``experiment.metrics_of`` gives offline: tracking_metrics + ``diverged_at``."""
    import numpy as np

    from quad_gpebo_control.metrics import divergence_time, tracking_metrics

    data = np.load(path)
    t, state, ref = data["t"], data["state"], data["reference"]
    n = len(t)
    if state.shape[0] < n + 1 or np.isnan(ref[:, :3]).any():
        missing = int(np.isnan(ref[:, 0]).sum())
        raise RuntimeError(f"incomplete trace {path}: {state.shape[0] - 1} of {n} steps, "
                           f"{missing} references missing")
    out = tracking_metrics(t, state[:n, :3] - ref[:, :3])
    out["diverged_at"] = divergence_time(t, state[:n], ref)
    return out


def run_via_nodes(config_path: str | Path, schemes=("gpebo", "eso", "none"), duration: float | None = None, *,
                  domain_id: int | None = None, quiet: bool = True, timeout: float | None = None,
                  **launch_kwargs) -> dict:
    """Run each scheme through the three nodes in lockstep; metrics as the offline runner gives them.

    ``schemes`` are the offline runner's ids (``gpebo``, ``eso``, ``nftsm`` = observer ``none``)
    or observer kinds. Returns ``{"schemes": {scheme: metrics}, "runs": {scheme: plant report}}``
    where ``metrics`` is what ``experiment.metrics_of`` gives offline: ``ISE``, ``IAE``, ``RMSE``,
    ``peak`` per axis x, y, z (:func:`~quad_gpebo_control.metrics.tracking_metrics` of the true
    position minus the ``reference`` messages, per step) and ``diverged_at``. The data come from
    the plant's trace (``trace_path``), not from a bag. Raises RuntimeError naming the scheme and
    node if a run fails.
    """
    out: dict = {"schemes": {}, "runs": {}}
    for scheme in schemes:
        if scheme not in SCHEME_KINDS:
            raise ConfigError("schemes", f"got {scheme!r}; allowed: {', '.join(SCHEME_KINDS)}")
        with tempfile.TemporaryDirectory(prefix="quad_gpebo_trace_") as tmp:
            trace = Path(tmp) / "trace.npz"
            result = launch(config_path, SCHEME_KINDS[scheme], domain_id=domain_id, timing="lockstep",
                            duration=duration, trace_path=trace, quiet=quiet, timeout=timeout, **launch_kwargs)
            if result.returncode != 0 or not trace.exists():
                tail = "\n".join(result.output[-20:])
                raise RuntimeError(f"scheme {scheme}: run failed ({result.failed}, code {result.returncode})\n{tail}")
            out["schemes"][scheme] = _metrics_from_trace(trace)
            out["runs"][scheme] = result.report
            out.setdefault("summaries", {})[scheme] = result.summary
            out.setdefault("missed", {})[scheme] = result.missed
    return out


def bench_nodes(config_path: str | Path, duration: float = 50.0, *, realtime_duration: float = 10.0,
                realtime_rates=(500.0, 1000.0), scheme: str = "gpebo", domain_id: int | None = None,
                quiet: bool = True, executor: str | None = None) -> dict:
    """Lockstep throughput and latency, and real-time runs at each rate.

    Returns ``{"lockstep": {"cycles_per_s", "latency_ms": {p50, p99, max}, "steps", "wall_s"},
    "realtime": {"500": {"missed_deadlines", "late", "missing", "stale_ticks", "watchdog_ticks",
    "latency_ms", "lateness_ms"}, ...}}``.
    """
    node_params = {"all": {"executor": executor}} if executor else None

    def run(timing: str, dur: float, rate: float | None) -> dict:
        extra = {"all": {"control_rate": float(rate)}} if rate else None
        res = launch(config_path, scheme, domain_id=domain_id, timing=timing, duration=dur, quiet=quiet,
                     extra_params=extra, node_params=node_params, timeout=dur * 10 + 120)
        if res.returncode != 0 or res.report is None:
            tail = "\n".join(res.output[-20:])
            raise RuntimeError(f"bench {timing} run failed ({res.failed}, code {res.returncode})\n{tail}")
        return res.report

    rep = run("lockstep", duration, None)
    out: dict = {"scheme": scheme, "lockstep": {k: rep[k] for k in ("steps", "wall_s", "cycles_per_s",
                                                                   "latency_ms")}}
    out["lockstep"]["counts"] = {k: rep["counts"][k] for k in ("republished", "rejected")}
    out["realtime"] = {}
    for rate in realtime_rates:
        r = run("realtime", realtime_duration, rate)
        c = r["counts"]
        out["realtime"][f"{rate:g}"] = dict(steps=r["steps"], **{k: c[k] for k in (
            "missed_deadlines", "late", "missing", "stale_ticks", "out_of_order", "watchdog_ticks")},
            latency_ms=r["latency_ms"], lateness_ms=r.get("lateness_ms"))
    return out


# --------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------

def add_launch_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ``quad-gpebo launch`` arguments."""
    parser.add_argument("config", nargs="?", default=None,
                        help="scenario params file (default: the packaged paper.yaml)")
    parser.add_argument("--scheme", choices=("gpebo", "eso", "none", "nftsm"), default="gpebo",
                        help="observer kind (nftsm = none)")
    parser.add_argument("--timing", choices=("lockstep", "realtime"), default="lockstep")
    parser.add_argument("--duration", type=float, default=None, help="run length [s] (default: the config's)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID (default: the environment's, 0 when unset)")
    parser.add_argument("--no-record", dest="record", action="store_false",
                        help="do not record (by default every run is recorded to OUTPUT_DIR/<scheme>-<UTC time>)")
    parser.add_argument("--output-dir", default="bags", help="bag directory (default: bags)")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage (default: mcap)")
    parser.add_argument("--set", action="append", default=[], metavar="NODE:NAME=VALUE",
                        help="override a parameter, e.g. plant:duration=10 or all:control_rate=500 (YAML value)")
    parser.add_argument("--executor", choices=("events", "single"), default=None, help="rclpy executor of the nodes")
    parser.add_argument("--no-prefix", action="store_true", help="do not prefix output lines with [node]")
    return parser


def _default_config() -> Path:
    from quad_gpebo_control.params import default_config_path

    return default_config_path()


def _parse_set(items: list[str]) -> dict:
    out: dict = {}
    for item in items:
        try:
            target, rest = item.split(":", 1)
            name, text = rest.split("=", 1)
        except ValueError:
            raise ConfigError("--set", f"got {item!r}; allowed: NODE:NAME=VALUE") from None
        out.setdefault(target, {})[name] = yaml.safe_load(text)
    return out


def run_launch(args: argparse.Namespace) -> int:
    """Run :func:`launch` from parsed :func:`add_launch_arguments` arguments; returns the exit code."""
    try:
        config = args.config or _default_config()
        record = {"output_dir": args.output_dir, "storage": args.storage} if args.record else None
        node_params = {"all": {"executor": args.executor}} if args.executor else None
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
        try:
            result = launch(config, args.scheme, domain_id=args.domain_id, timing=args.timing, record=record,
                            extra_params=_parse_set(args.set), node_params=node_params,
                            log_prefix=not args.no_prefix, duration=args.duration)
        finally:
            if previous is not None:
                signal.signal(signal.SIGTERM, previous)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return result.returncode


def main_launch(argv: list[str] | None = None) -> int:
    """``python -m quad_gpebo_control.ros.launcher``: parse ``argv`` and run."""
    parser = add_launch_arguments(argparse.ArgumentParser(prog="quad-gpebo launch", description=__doc__.split("\n")[0]))
    return run_launch(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main_launch())
