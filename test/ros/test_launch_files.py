"""The launch files, run with the real ROS 2 Jazzy launch library (../shared/tools/ros2-launch-check).

The checker colcon-builds the package from this source tree (with this .venv's colcon), resolves the
launch file in share/quad_gpebo_control/launch as ``ros2 launch`` does, runs it under
``launch.LaunchService`` and reports one JSON line (processes, exit codes, nodes and topics in the
graph). Each run gets its own leased ROS domain (``--domain-id``); the five runs go concurrently (three
at a time) to keep the suite short: sim.launch.py flies gpebo and none on the paper's vehicle and eso on
``vehicle:=x500``, sim.launch.xml eso on ``vehicle:=crazyflie``. Skipped, with the reason, where the
checker is absent (a user's checkout) or its venv cannot be set up.

Also here (no checker needed): parameters given the way launch_ros passes ``parameters=[{...}]`` -- a
params file with one section named after the node -- are accepted, and a bad value or an unknown key
is refused with one ``error: parameter 'NAME': ...; allowed: ...`` line, for all five nodes.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
import yaml

from conftest import DomainLease
from quad_gpebo_control.bag.reader import open_bag

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"
CHECKER_REL = Path("shared") / "tools" / "ros2-launch-check"
SIM_DURATION = 4.0  # s of simulated flight per run (lockstep: ~2-4 s wall here)
LOOP_TOPICS = ("pose", "rotor_speeds", "estimate/odometry", "estimate/disturbance", "reference")
VIZ_TOPICS = ("viz/flown_path", "viz/reference_path", "viz/vehicle")


def _checker_dir() -> Path | None:
    """``../shared/tools/ros2-launch-check`` beside the repository (or beside a worktree's parent)."""
    for base in (REPO.parent, REPO.parent.parent):
        if (base / CHECKER_REL / "run_launch.py").is_file():
            return base / CHECKER_REL
    return None


@pytest.fixture(scope="module")
def checker():
    """The checker directory, its venv set up (setup.sh is idempotent: ``up to date`` when cached)."""
    where = _checker_dir()
    if where is None:
        pytest.skip(f"no {'..' / CHECKER_REL} beside the repository: the launch files are not checked here")
    env = dict(os.environ)
    if shutil.which("python3.11") is None and sys.version_info[:2] == (3, 11):
        env["PYTHON"] = sys.executable
    try:
        proc = subprocess.run(["bash", str(where / "setup.sh")], env=env, capture_output=True, text=True,
                              timeout=600)
    except subprocess.TimeoutExpired:
        pytest.skip("ros2-launch-check setup.sh did not finish within 600 s")
    if proc.returncode != 0:
        tail = " | ".join((proc.stdout + proc.stderr).strip().splitlines()[-3:])
        pytest.skip(f"ros2-launch-check venv cannot be set up: {tail}")
    return where


def _colcon() -> Path:
    return Path(sys.executable).parent / "colcon"


def _check(checker: Path, target: str, args: list[str], log: Path) -> dict:
    lease = DomainLease(f"launch-check:{target}:{args}")  # the machine-wide leases of conftest's ros_env
    try:
        argv = [sys.executable, str(checker / "run_launch.py"), str(REPO), target,
                "--domain-id", str(lease.domain_id), "--duration", "90", "--require-clean-exit",
                "--colcon", str(_colcon()), *args]
        with open(log, "w") as err:
            proc = subprocess.run(argv, cwd=REPO, stdout=subprocess.PIPE, stderr=err, text=True, timeout=240)
        lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
        result = json.loads(lines[-1]) if lines else {"ok": False, "error": f"no JSON (exit {proc.returncode})"}
        result["_returncode"] = proc.returncode
        result["_log"] = log.read_text(errors="replace")
        result["_domain"] = lease.domain_id
        return result
    finally:
        lease.release()


@pytest.fixture(scope="module")
def runs(checker, tmp_path_factory):
    """All checker runs, three at a time: {name: (JSON result, bag directory or None)}."""
    tmp = tmp_path_factory.mktemp("launch_check")
    expect = [a for t in LOOP_TOPICS + VIZ_TOPICS for a in ("--expect-topic", f"/quad/{t}")]
    jobs = {}
    for scheme in ("gpebo", "none"):  # eso: the XML file's run
        bags = tmp / f"bags-{scheme}"
        jobs[f"sim-{scheme}"] = ("sim.launch.py", [*expect, f"scheme:={scheme}", f"duration:={SIM_DURATION}",
                                                   f"bag_dir:={bags}"], bags)
    bags = tmp / "bags-vehicle"  # a shipped vehicle layered over the params file; scheme:= beats its node section
    jobs["sim-vehicle"] = ("sim.launch.py", [*expect, "scheme:=eso", "vehicle:=x500", f"duration:={SIM_DURATION}",
                                             f"bag_dir:={bags}"], bags)
    bags = tmp / "bags-fused"  # the observer and the controller in one process
    jobs["sim-fused"] = ("sim.launch.py", [*expect, "--expect-node", "/quad/observer", "--expect-node",
                                           "/quad/controller", "fused:=true", f"duration:={SIM_DURATION}",
                                           f"bag_dir:={bags}"], bags)
    bags = tmp / "bags-xml"
    jobs["sim-xml"] = ("sim.launch.xml", [*expect, "scheme:=eso", "vehicle:=crazyflie", f"duration:={SIM_DURATION}",
                                          f"bag_dir:={bags}"], bags)
    remapped = [a for t in LOOP_TOPICS for a in ("--expect-topic", f"/sim/{t}")]
    jobs["estimator_controller"] = (str(REPO / "test" / "launch_files" / "own_plant.launch.py"), remapped, None)
    with ThreadPoolExecutor(max_workers=3) as pool:
        futures = {name: pool.submit(_check, checker, target, args, tmp / f"{name}.log")
                   for name, (target, args, _) in jobs.items()}
        return {name: (f.result(), jobs[name][2]) for name, f in futures.items()}


def _summary(result: dict) -> str:
    keep = ("ok", "stage", "error", "ended_by", "shutdown_reason", "clean_exit", "died_early", "errors")
    text = json.dumps({k: result.get(k) for k in keep} | {"graph": {k: result.get("graph", {}).get(k) for k in (
        "seen_nodes", "missing_nodes", "missing_topics")}})
    return text + "\n" + result.get("_log", "")[-3000:]


def _assert_clean_run(result: dict, nodes: set[str]) -> None:
    assert result["ok"] and result["_returncode"] == 0, _summary(result)
    assert result["clean_exit"] and not result["died_early"] and not result["leftover_processes"], _summary(result)
    # the plant flew its duration and its exit ended the launch (OnProcessExit -> Shutdown)
    assert result["ended_by"] == "processes_exited", _summary(result)
    plant = [p for p in result["processes"] if p["node"].endswith("/plant")]
    assert len(plant) == 1 and plant[0]["exit_code"] == 0 and plant[0]["exited_before_shutdown"], _summary(result)
    graph = result["graph"]
    assert set(graph["expected_nodes"]) == nodes and graph["all_nodes_visible"], _summary(result)
    assert not graph["missing_topics"], _summary(result)
    assert {p["node"] for p in result["processes"]} == nodes
    assert all("/install/quad_gpebo_control/lib/quad_gpebo_control/" in p["cmd"][0] for p in result["processes"])


def _assert_bag(bags: Path, scheme: str) -> None:
    (bag,) = list(bags.iterdir())
    assert bag.name.startswith(f"{scheme}-")
    steps = int(SIM_DURATION * 1000)
    with open_bag(bag) as b:
        counts = {name: t.count for name, t in b.info().topics.items()}
    for topic in LOOP_TOPICS:  # the recorder's gate: the whole lockstep run is in the bag
        assert counts[f"/quad/{topic}"] >= steps, (topic, counts)


SIM_NODES = {"/quad/plant", "/quad/observer", "/quad/controller", "/quad/recorder"}


@pytest.mark.integration
@pytest.mark.parametrize("scheme", ["gpebo", "none"])
def test_sim_launch_py_flies_a_scheme_and_ends_cleanly(runs, scheme):
    result, bags = runs[f"sim-{scheme}"]
    _assert_clean_run(result, SIM_NODES)
    assert result["mode"] == "pkg file" and result["launch_file_in_share"].endswith(
        "share/quad_gpebo_control/launch/sim.launch.py")
    assert result["shutdown_reason"] == "the plant finished"
    assert f"ready: kind {scheme}, lockstep" in result["_log"]  # dict parameters reached the observer
    _assert_bag(bags, scheme)


@pytest.mark.integration
def test_sim_launch_py_flies_a_shipped_vehicle(runs):
    """``vehicle:=x500``: config/vehicles/x500.yaml reaches all three nodes (the plant flies the X500: its
    rotors settle near the X500's hover speed, 769 rad/s, within [0, 1000]); ``scheme:=eso`` (a launch
    argument, passed as the node's own section after the files) beats paper.yaml's ``/**/observer`` kind."""
    result, bags = runs["sim-vehicle"]
    _assert_clean_run(result, SIM_NODES)
    assert "ready: kind eso, lockstep" in result["_log"]
    _assert_bag(bags, "eso")
    _assert_rotors_near(bags, 1000.0, 769.1)


def _assert_rotors_near(bags: Path, w_max: float, hover: float) -> None:
    """The bag's rotor speeds are in [0, w_max] and their last 0.5 s within 5 % of ``hover`` [rad/s]."""
    from quad_sim.bag.evaluate import load_run

    (bag,) = list(bags.iterdir())
    omega = load_run(bag).omega[:, 0]
    assert omega.min() >= 0.0 and omega.max() <= w_max
    assert abs(omega[-500:].mean() - hover) < 0.05 * hover, omega[-500:].mean()


@pytest.mark.integration
def test_sim_launch_py_fused_flies_with_one_estimator_controller_process(runs):
    result, bags = runs["sim-fused"]
    assert result["ok"] and result["_returncode"] == 0, _summary(result)
    assert result["clean_exit"] and not result["died_early"] and not result["leftover_processes"], _summary(result)
    assert result["ended_by"] == "processes_exited" and result["shutdown_reason"] == "the plant finished"
    assert set(result["graph"]["seen_nodes"]) >= SIM_NODES and not result["graph"]["missing_topics"], \
        _summary(result)
    commands = [p["cmd"] for p in result["processes"]]
    assert len(commands) == 3 and sum("estimator_controller_node" in c[0] for c in commands) == 1, commands
    assert "ready: kind gpebo, lockstep" in result["_log"]  # the observer's section reached it
    _assert_bag(bags, "gpebo")


@pytest.mark.integration
def test_sim_launch_xml_flies_and_ends_cleanly(runs):
    result, bags = runs["sim-xml"]
    _assert_clean_run(result, SIM_NODES)
    assert result["launch_file_in_share"].endswith("share/quad_gpebo_control/launch/sim.launch.xml")
    assert "ready: kind eso, lockstep" in result["_log"]
    _assert_bag(bags, "eso")
    # vehicle:=crazyflie reached the nodes: the rotors settle near the Crazyflie's hover speed, 1788.6 rad/s
    _assert_rotors_near(bags, 2500.0, 1788.6)


@pytest.mark.integration
def test_estimator_controller_launch_runs_with_your_own_plant(runs):
    result, _ = runs["estimator_controller"]
    _assert_clean_run(result, {"/sim/plant", "/uav/observer", "/uav/controller"})
    topics = set(result["graph"]["topics"])
    assert not {f"/uav/{t}" for t in LOOP_TOPICS} & topics  # every loop topic was remapped
    assert "ready: kind gpebo, lockstep" in result["_log"]


# ----------------------------------------------------------------------------- launch_ros dict parameters

def _launch_ros_params_file(path: Path, node_fqn: str, values: dict) -> Path:
    """What launch_ros writes for ``Node(name=..., namespace=..., parameters=[values])``."""
    path.write_text(yaml.dump({node_fqn: {"ros__parameters": values}}, default_flow_style=False))
    return path


BAD = [  # node module, parameters, expected error line start, exit code
    ("quad_gpebo_control.ros.observer_node", "observer", {"timing": "fast"},
     "error: parameter 'timing': got 'fast'; allowed: a string, one of 'lockstep', 'realtime'", 2),
    ("quad_gpebo_control.ros.controller_node", "controller", {"executor": "multi"},
     "error: parameter 'executor': got 'multi'; allowed: a string, one of 'events', 'single'", 2),
    ("quad_sim.ros.plant_node", "plant", {"wait_for_subscriber": 2},
     "error: parameter 'wait_for_subscriber': unknown parameter in section '/quad/plant'; "
     "did you mean 'wait_for_subscribers'?", 2),
    ("quad_gpebo_control.bag.recorder_node", "recorder", {"storage": "zip"},
     "error: parameter 'storage': got 'zip'; allowed: a string, one of 'mcap', 'sqlite3'", 1),
    ("quad_gpebo_control.bag.player_node", "player", {"bag_pth": "x"},
     "error: parameter 'bag_pth': unknown parameter in section '/quad/player'; did you mean 'bag_path'?", 1),
]


@pytest.mark.integration
def test_launch_ros_dict_parameters_are_validated_like_any_other(ros_env, tmp_path):
    procs = []
    for i, (module, node, values, _, _) in enumerate(BAD):
        params = _launch_ros_params_file(tmp_path / f"bad{i}.yaml", f"/quad/{node}", values)
        first = ["--params-file", str(CONFIG)] if node in ("plant", "observer", "controller") else []
        argv = [sys.executable, "-m", module, "--ros-args", *first, "--params-file", str(params),
                "-r", "__ns:=/quad", "-r", f"__node:={node}"]
        procs.append(subprocess.Popen(argv, env=ros_env.env, cwd=tmp_path, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
    # and good values: node-local ones with a schema value, accepted from the same kind of file
    good = _launch_ros_params_file(tmp_path / "good.yaml", "/quad/observer",
                                   {"timing": "realtime", "executor": "single", "kind": "eso", "use_sim_time": False})
    ok = subprocess.Popen([sys.executable, "-m", "quad_gpebo_control.ros.observer_node", "--ros-args",
                           "--params-file", str(CONFIG), "--params-file", str(good), "-r", "__ns:=/quad"],
                          env=ros_env.env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for proc, (module, _, values, line, code) in zip(procs, BAD):
            _, err = proc.communicate(timeout=60)
            lines = [x for x in err.splitlines() if x.strip() and "ROS_LOCALHOST_ONLY" not in x]
            assert proc.returncode == code, (module, values, err)
            assert lines == [line], (module, values, err)
        deadline = time.monotonic() + 60
        seen = ""
        while "ready:" not in seen and time.monotonic() < deadline and ok.poll() is None:
            seen += ok.stdout.readline()
        assert "ready: kind eso, realtime" in seen, seen
    finally:
        for proc in (*procs, ok):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        ok.communicate(timeout=20)
    assert ok.returncode == 0
