"""The layers import only downward: read from the import graph of every module (``ast``, lazy imports included).

From the bottom up::

    core       errors, numerics, frames, model, profiles, params/, observers/, control/   (no ROS, no numba)
    compiled   kernels/ (numba: the core's arithmetic, compiled), numba_cache, observers/stage.py
    quad_sim   plant, disturbances (the simulated vehicle), stepping and plant_loop (the plant node's run)
    offline    simulation, continuous, experiment, metrics, plots, montecarlo/, kernels/__main__ (warm-up)
    ros        ros/ (messages, the node skeleton, the nodes)
    tools      launch/ (supervision, runs through the nodes), bag/
    cli        cli.py

A module may import its own layer or any layer below, never one above; no
layer below ``ros`` imports rclpy or a ROS message package. A new module must
be given a layer here.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("quad_gpebo_control", "quad_sim")

LAYERS = (
    ("core", ("quad_gpebo_control", "quad_gpebo_control.errors", "quad_gpebo_control.numerics",
              "quad_gpebo_control.frames", "quad_gpebo_control.model",
              "quad_gpebo_control.profiles", "quad_gpebo_control.params", "quad_gpebo_control.observers",
              "quad_gpebo_control.control")),
    ("compiled", ("quad_gpebo_control.kernels", "quad_gpebo_control.numba_cache",
                  "quad_gpebo_control.observers.stage")),
    ("quad_sim", ("quad_sim",)),
    ("offline", ("quad_gpebo_control.simulation", "quad_gpebo_control.stepped", "quad_gpebo_control.continuous",
                 "quad_gpebo_control.experiment",
                 "quad_gpebo_control.metrics", "quad_gpebo_control.plots", "quad_gpebo_control.montecarlo",
                 "quad_gpebo_control.kernels.__main__")),
    ("ros", ("quad_gpebo_control.ros",)),
    ("tools", ("quad_gpebo_control.launch", "quad_gpebo_control.bag")),
    ("cli", ("quad_gpebo_control.cli",)),
)
RANK = {name: i for i, (name, _) in enumerate(LAYERS)}
# a module of quad_sim/ that still sits in a higher layer, and why (none may be added)
PENDING: dict[str, str] = {}
# imported only by the ros layer and above (ament_index_python, a path lookup, is allowed below)
ROS_ONLY = frozenset({"rclpy", "rcl_interfaces", "builtin_interfaces", "geometry_msgs", "nav_msgs", "sensor_msgs",
                      "std_msgs", "trajectory_msgs", "rosgraph_msgs", "diagnostic_msgs", "visualization_msgs",
                      "launch", "launch_ros"})


def layer_of(module: str) -> str:
    """The layer of a module: its longest prefix in :data:`LAYERS`."""
    best, found = -1, None
    for name, prefixes in LAYERS:
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, found = len(p), name
    if found is None:
        raise KeyError(f"{module} has no layer: add it to LAYERS in test/contracts/test_layering.py")
    return found


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(module: str, source: str, is_package: bool, known: set[str]) -> set[str]:
    """Every module ``module`` imports (lazy ones included), resolved to our modules or top-level names."""
    package = module if is_package else module.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # "from pkg import module" imports pkg.module
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in known else target)
    return out


def graph(root: Path = REPO) -> dict[str, set[str]]:
    files = {module_name(p, root): p for pkg in PACKAGES for p in (root / pkg).rglob("*.py")}
    known = set(files)
    return {m: imports_of(m, p.read_text(encoding="utf-8"), p.name == "__init__.py", known) for m, p in files.items()}


def upward_imports(g: dict[str, set[str]]) -> list[str]:
    bad = []
    for module, targets in sorted(g.items()):
        rank = RANK[layer_of(module)]
        for t in sorted(targets):
            if t.split(".")[0] in PACKAGES and RANK[layer_of(t)] > rank:
                bad.append(f"{module} ({layer_of(module)}) imports {t} ({layer_of(t)})")
            elif t.split(".")[0] in ROS_ONLY and rank < RANK["ros"]:
                bad.append(f"{module} ({layer_of(module)}) imports {t} (ROS)")
    return bad


GRAPH = graph()


def test_every_module_has_a_layer():
    missing = []
    for module in GRAPH:
        try:
            layer_of(module)
        except KeyError as err:
            missing.append(str(err))
    assert not missing


def test_imports_only_point_down_and_no_ros_below_the_ros_layer():
    bad = upward_imports(GRAPH)
    assert not bad, "upward imports:\n" + "\n".join(bad)


def quad_sim_reaching_up(g: dict[str, set[str]]) -> dict[str, list[str]]:
    """Modules of the package ``quad_sim`` (whatever layer :data:`LAYERS` gives them) and what they import
    above the ``quad_sim`` layer."""
    top = RANK["quad_sim"]
    out = {}
    for module, targets in sorted(g.items()):
        if module.split(".")[0] == "quad_sim":
            up = sorted(t for t in targets if t.split(".")[0] in PACKAGES and RANK[layer_of(t)] > top)
            if up:
                out[module] = up
    return out


def test_quad_sim_sits_below_the_offline_runner_and_ros():
    """quad_sim/ is the simulated vehicle: it imports only itself, the core and the compiled kernels.

    Read from the package, not from its entry in LAYERS, so that moving a module of quad_sim/ to a higher
    layer does not hide its import; an exception must be in PENDING, and an entry there must still be needed.
    """
    reaching = quad_sim_reaching_up(GRAPH)
    assert set(reaching) <= set(PENDING), f"quad_sim imports above its layer: {reaching}"
    assert set(PENDING) <= set(reaching), f"stale PENDING entries: {sorted(set(PENDING) - set(reaching))}"


def test_the_quad_sim_check_catches_a_module_moved_up(monkeypatch):
    """A module of quad_sim/ moved to the offline layer and importing from it passes the layer check
    and is reported by this one."""
    moved = tuple((name, prefixes + ("quad_sim.plant_loop",) if name == "offline" else prefixes)
                  for name, prefixes in LAYERS)
    monkeypatch.setattr(sys.modules[__name__], "LAYERS", moved)
    g = {m: set(t) for m, t in GRAPH.items()}
    g["quad_sim.plant_loop"].add("quad_gpebo_control.simulation")
    assert layer_of("quad_sim.plant_loop") == "offline"
    assert upward_imports(g) == []
    assert quad_sim_reaching_up(g) == {"quad_sim.plant_loop": ["quad_gpebo_control.simulation"]}


def test_the_core_imports_no_numba_and_no_rclpy():
    for module, targets in GRAPH.items():
        if layer_of(module) == "core":
            assert not {t.split(".")[0] for t in targets} & ({"numba"} | ROS_ONLY), module


@pytest.mark.parametrize("source, module, expected", [
    ("from quad_gpebo_control.simulation import simulate\n", "quad_gpebo_control.model", "simulation"),
    ("def f():\n    from ..ros import topics\n", "quad_gpebo_control.params.schema", "ros.topics"),
    ("import rclpy\n", "quad_sim.plant", "rclpy"),
    ("from quad_gpebo_control.ros.codec import period_ns\n", "quad_sim.plant", "codec"),
])
def test_the_check_catches_an_upward_import(source, module, expected):
    """An upward import (here a made-up one, lazy or not) is reported."""
    known = set(GRAPH)
    g = dict(GRAPH)
    g[module] = imports_of(module, source, False, known)
    bad = upward_imports(g)
    assert len(bad) == 1 and expected in bad[0] and bad[0].startswith(module)


def test_choice_sets_have_one_definition():
    """The implementations accept exactly the choices the schemas declare (params.schema defines them)."""
    from quad_gpebo_control import observers, params
    from quad_gpebo_control.kernels import program

    assert tuple(observers.OBSERVER_KINDS) == params.OBSERVER_KINDS
    assert tuple(program._TRAJECTORIES) == params.TRAJECTORY_KINDS
    assert set(params.SCHEMES.values()) <= set(params.OBSERVER_KINDS)
