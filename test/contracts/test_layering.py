"""Folders are layers and the two packages import one way: read from the import graph of every module (``ast``,
lazy imports included).

Every folder (a package directory) is one layer, listed in :data:`FOLDERS` from the bottom up; a module's layer
is its folder's, looked up exactly (a new folder has no layer until it is listed: no prefix catches it). A module
may import its own folder or a folder listed before it, never one after it::

    quad_gpebo_control/            core: numpy only (no ROS, no numba)
      (root)       errors, numerics, frames, model, profiles, blas
      params/      typed, validated parameters
      observers/   GPEBO, ESO, finite difference
      control/     CNFTSM, command filter, allocation, trajectories
    quad_gpebo_control/kernels/    compiled: the core's equations (numba) and their cache
    quad_sim/      (root)          plant: the simulated vehicle, disturbances, the RotorPy backend, the plant's run
    quad_sim/offline/              the closed loop offline, stepped, continuous, experiment, metrics, figures
    quad_gpebo_control/ros/        ros: messages, the node skeleton, the observer and controller nodes
    quad_gpebo_control/bag/        ros: rosbag2 writer, reader, repair, player and recorder nodes
    quad_sim/bag/                  bags against the offline loop (evaluate, export)
    quad_sim/montecarlo/           sweeps and tuning
    quad_sim/ros/                  ros: the plant node
    quad_sim/launch/               tools: the supervisor (it starts a plant), the study through the nodes
    quad_sim/cli/                  tools: quad-gpebo, the kernels' warm-up

quad_gpebo_control is what would fly and never imports quad_sim; quad_sim is the plant and whatever needs one.
Only the folders marked ros may import rclpy or a ROS message package; no core folder imports numba. Apart
from the layer order, two checks read the graph by folder and by package alone (so a wrong entry in
:data:`FOLDERS` cannot hide them): no two folders import each other, and quad_gpebo_control imports nothing of
quad_sim. ``python scripts/layers_diagram.py`` draws :data:`FOLDERS` and the graph (docs/layers.md).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("quad_gpebo_control", "quad_sim")  # the second may import the first, never the reverse

# (folder, layer, may import ROS), bottom up
FOLDERS = (
    ("quad_gpebo_control", "core", False),
    ("quad_gpebo_control.params", "core", False),
    ("quad_gpebo_control.observers", "core", False),
    ("quad_gpebo_control.control", "core", False),
    ("quad_gpebo_control.kernels", "compiled", False),
    ("quad_sim", "plant", False),
    ("quad_sim.offline", "offline", False),
    ("quad_gpebo_control.ros", "ros", True),
    ("quad_gpebo_control.bag", "ros", True),
    ("quad_sim.bag", "offline over bags", False),
    ("quad_sim.montecarlo", "offline", False),
    ("quad_sim.ros", "ros", True),
    ("quad_sim.launch", "tools", False),
    ("quad_sim.cli", "tools", False),
)
RANK = {folder: i for i, (folder, _, _) in enumerate(FOLDERS)}
ROS_FOLDERS = frozenset(folder for folder, _, ros in FOLDERS if ros)
CORE_FOLDERS = frozenset(folder for folder, layer, _ in FOLDERS if layer == "core")
# imported only by the ros folders (ament_index_python, a path lookup, is allowed below)
ROS_ONLY = frozenset({"rclpy", "rcl_interfaces", "builtin_interfaces", "geometry_msgs", "nav_msgs", "sensor_msgs",
                      "std_msgs", "trajectory_msgs", "rosgraph_msgs", "diagnostic_msgs", "visualization_msgs",
                      "launch", "launch_ros"})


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


def graph(root: Path = REPO) -> tuple[dict[str, set[str]], set[str]]:
    """The import graph of our modules, and which of them are packages (``__init__.py``)."""
    files = {module_name(p, root): p for pkg in PACKAGES for p in (root / pkg).rglob("*.py")}
    known = set(files)
    packages = {m for m, p in files.items() if p.name == "__init__.py"}
    return ({m: imports_of(m, p.read_text(encoding="utf-8"), m in packages, known) for m, p in files.items()},
            packages)


GRAPH, PACKAGE_MODULES = graph()


def folder_of(module: str, packages: set[str] = PACKAGE_MODULES) -> str:
    """The folder holding ``module``: itself for a package (its ``__init__.py``), else its parent."""
    return module if module in packages else module.rpartition(".")[0]


def target_folder(target: str, packages: set[str] = PACKAGE_MODULES) -> str:
    """The folder of an imported name of ours (a module, a package, or a name taken from a package)."""
    while target and target not in GRAPH and target not in packages:
        target = target.rpartition(".")[0]
    return folder_of(target, packages)


def rank_of(folder: str) -> int:
    """The folder's place in :data:`FOLDERS` (exact: a folder not listed there has none)."""
    if folder not in RANK:
        raise KeyError(f"folder {folder} has no layer: add it to FOLDERS in test/contracts/test_layering.py")
    return RANK[folder]


def ours(target: str) -> bool:
    return target.split(".")[0] in PACKAGES


def upward_imports(g: dict[str, set[str]]) -> list[str]:
    """Imports of a folder listed later than the importer's, and ROS imports outside the ros folders."""
    bad = []
    for module, targets in sorted(g.items()):
        folder = folder_of(module)
        for t in sorted(targets):
            if ours(t) and rank_of(target_folder(t)) > rank_of(folder):
                bad.append(f"{module} ({folder}) imports {t} ({target_folder(t)}, a higher layer)")
            elif t.split(".")[0] in ROS_ONLY and folder not in ROS_FOLDERS:
                bad.append(f"{module} ({folder}) imports {t} (ROS)")
    return bad


def folder_graph(g: dict[str, set[str]]) -> dict[str, set[str]]:
    """Folder -> the other folders of ours it imports."""
    out: dict[str, set[str]] = {}
    for module, targets in g.items():
        here = folder_of(module)
        out.setdefault(here, set()).update(target_folder(t) for t in targets if ours(t) and target_folder(t) != here)
    return out


def mutual_pairs(edges: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted((a, b) for a, targets in edges.items() for b in targets if a < b and a in edges.get(b, set()))


def package_edges(g: dict[str, set[str]]) -> dict[str, set[str]]:
    """Package -> the other packages of ours its modules import."""
    out: dict[str, set[str]] = {}
    for module, targets in g.items():
        here = module.split(".")[0]
        out.setdefault(here, set()).update(t.split(".")[0] for t in targets if ours(t) and t.split(".")[0] != here)
    return out


def test_every_folder_has_a_layer_and_every_listed_folder_exists():
    assert not {folder_of(m) for m in GRAPH} ^ set(RANK)


def test_imports_only_point_down_and_no_ros_outside_the_ros_folders():
    bad = upward_imports(GRAPH)
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_no_two_folders_import_each_other():
    assert mutual_pairs(folder_graph(GRAPH)) == []


def test_the_packages_import_one_way():
    """quad_sim uses quad_gpebo_control; quad_gpebo_control (what would fly) knows nothing of the simulator."""
    assert package_edges(GRAPH) == {"quad_gpebo_control": set(), "quad_sim": {"quad_gpebo_control"}}


def test_the_core_imports_no_numba_and_no_rclpy():
    for module, targets in GRAPH.items():
        if folder_of(module) in CORE_FOLDERS:
            assert not {t.split(".")[0] for t in targets} & ({"numba"} | ROS_ONLY), module


def with_import(module: str, source: str) -> dict[str, set[str]]:
    """The graph with a made-up import added to ``module``."""
    g = {m: set(t) for m, t in GRAPH.items()}
    g[module] |= imports_of(module, source, module in PACKAGE_MODULES, set(GRAPH))
    return g


@pytest.mark.parametrize("source, module, expected", [
    ("from quad_sim.offline.simulation import simulate\n", "quad_gpebo_control.model", "simulation"),
    ("def f():\n    from ..ros import topics\n", "quad_gpebo_control.params.schema", "ros.topics"),
    ("import rclpy\n", "quad_sim.plant", "rclpy"),
    ("from quad_gpebo_control.ros.codec import period_ns\n", "quad_sim.plant", "codec"),
    ("from ..kernels import stages\n", "quad_gpebo_control.control.cnftsm", "kernels.stages"),
    ("from .. import montecarlo\n", "quad_sim.offline.experiment", "montecarlo"),
    ("from quad_gpebo_control import bag\n", "quad_gpebo_control.ros.codec", "bag"),
])
def test_the_check_catches_an_upward_import(source, module, expected):
    """An upward import (here a made-up one, lazy or not, of a module or of a package) is reported."""
    bad = upward_imports(with_import(module, source))
    assert len(bad) == 1 and expected in bad[0] and bad[0].startswith(module)


def test_a_folder_pair_importing_each_other_is_caught():
    g = with_import("quad_gpebo_control.observers.gpebo", "from ..control import allocation\n")
    assert mutual_pairs(folder_graph(g)) == [("quad_gpebo_control.control", "quad_gpebo_control.observers")]


def test_the_package_check_does_not_rely_on_the_folder_list(monkeypatch):
    """With every folder given one layer the layer check sees nothing; the package check still sees
    quad_gpebo_control importing quad_sim."""
    monkeypatch.setattr(sys.modules[__name__], "RANK", dict.fromkeys(RANK, 0))
    g = with_import("quad_gpebo_control.model", "from quad_sim.offline import metrics\n")
    assert upward_imports(g) == []
    assert package_edges(g)["quad_gpebo_control"] == {"quad_sim"}


def test_a_new_folder_has_no_layer_until_listed():
    """No prefix catches a new folder (quad_gpebo_control.tools here): its modules fail the check."""
    g = {**GRAPH, "quad_gpebo_control.tools.thing": {"quad_gpebo_control.errors"}}
    with pytest.raises(KeyError, match="quad_gpebo_control.tools has no layer"):
        upward_imports(g)


def test_choice_sets_have_one_definition():
    """The implementations accept exactly the choices the schemas declare (params.schema defines them)."""
    from quad_gpebo_control import observers, params
    from quad_gpebo_control.kernels import program

    assert tuple(observers.OBSERVER_KINDS) == params.OBSERVER_KINDS
    assert tuple(program._TRAJECTORIES) == params.TRAJECTORY_KINDS
    assert set(params.SCHEMES.values()) <= set(params.OBSERVER_KINDS)
