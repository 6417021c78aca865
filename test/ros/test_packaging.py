"""The package builds with colcon into a clean tree and installs the ROS layout.

One colcon build (module fixture, a few seconds) into a temporary directory;
the source tree must stay untouched.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

PKG = "quad_gpebo_control"
REPO_ROOT = Path(__file__).resolve().parents[2]
EXECUTABLES = ("quad-gpebo", "plant_node", "observer_node", "controller_node",
               "recorder_node", "player_node")
SKIP_IN_SNAPSHOT = {".git", ".venv", "__pycache__", ".pytest_cache", ".hypothesis",
                    ".ruff_cache"}

pytestmark = pytest.mark.slow


def _colcon() -> str:
    beside_python = Path(sys.executable).with_name("colcon")
    found = str(beside_python) if beside_python.exists() else shutil.which("colcon")
    if found is None:
        pytest.skip("colcon is not installed (pip install -r requirements.txt)")
    return found


def _source_tree() -> set[str]:
    paths = set()
    for dirpath, dirnames, filenames in os.walk(REPO_ROOT):
        dirnames[:] = [d for d in dirnames
                       if d not in SKIP_IN_SNAPSHOT and not d.endswith(".egg-info")]
        rel = Path(dirpath).relative_to(REPO_ROOT)
        paths.update(str(rel / name) for name in dirnames + filenames)
    return paths


@pytest.fixture(scope="module")
def colcon_build(tmp_path_factory):
    """Run colcon build once; return (workspace dir, install prefix of the package, source-tree diff)."""
    colcon = _colcon()
    ws = tmp_path_factory.mktemp("colcon_ws")
    env = dict(os.environ, COLCON_HOME=str(ws / "colcon_home"))  # ignore the user's colcon defaults
    before = _source_tree()
    proc = subprocess.run(
        [colcon, "--log-base", str(ws / "log"), "build",
         "--base-paths", str(REPO_ROOT), "--packages-select", PKG,
         "--build-base", str(ws / "build"), "--install-base", str(ws / "install")],
        check=False, cwd=ws, env=env, capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 0, f"colcon build failed:\n{proc.stdout}\n{proc.stderr}"
    created = _source_tree() - before
    return ws, ws / "install" / PKG, created


def _installed_env(prefix: Path) -> dict[str, str]:
    """What `source install/setup.bash` would add, and nothing from the source tree."""
    purelib = Path(sysconfig.get_path("purelib", vars={"base": str(prefix)}))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    env["PYTHONPATH"] = str(purelib)
    env["AMENT_PREFIX_PATH"] = str(prefix)
    return env


def test_colcon_installs_the_ros_layout(colcon_build):
    _, prefix, _ = colcon_build
    assert (prefix / "share/ament_index/resource_index/packages" / PKG).is_file()
    assert (prefix / "share" / PKG / "package.xml").is_file()
    config = prefix / "share" / PKG / "config"
    assert config.is_dir()
    expected = {p.name for p in (REPO_ROOT / "config").glob("*") if p.suffix in (".yaml", ".xml", ".rviz")}
    assert {p.name for p in config.iterdir()} == expected | {"vehicles"}
    vehicles = {p.name for p in (REPO_ROOT / "config" / "vehicles").glob("*.yaml")}
    assert vehicles and {p.name for p in (config / "vehicles").iterdir()} == vehicles
    assert "quad.rviz" in expected
    # ros2 launch PKG NAME looks in share/PKG (data_files)
    launch = {p.name for p in (prefix / "share" / PKG / "launch").iterdir()}
    assert launch == {p.name for p in (REPO_ROOT / "launch").glob("*.launch.*")}
    assert {"sim.launch.py", "sim.launch.xml", "estimator_controller.launch.py"} <= launch


@pytest.mark.parametrize("name", EXECUTABLES)
def test_colcon_installs_executable(colcon_build, name):
    _, prefix, _ = colcon_build
    exe = prefix / "lib" / PKG / name
    assert exe.is_file() and os.access(exe, os.X_OK)
    shebang = exe.read_text().splitlines()[0]
    assert shebang.startswith("#!") and "python" in shebang


def test_installed_package_carries_the_dds_profile(colcon_build):
    _, prefix, _ = colcon_build
    code = (
        "from ament_index_python.packages import get_package_share_directory as share\n"
        "import quad_gpebo_control.ros.dds as d\n"
        "print(d.__file__); print(d.LOOPBACK_PROFILE.is_file()); print(share('quad_gpebo_control'))"
    )
    proc = subprocess.run([sys.executable, "-c", code], check=False, env=_installed_env(prefix),
                          cwd=prefix, capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stderr
    module_file, profile_found, share = proc.stdout.split()
    assert Path(module_file).is_relative_to(prefix), "imported the source tree, not the install"
    assert profile_found == "True"
    assert Path(share) == prefix / "share" / PKG


def test_installed_cli_runs(colcon_build):
    _, prefix, _ = colcon_build
    exe = prefix / "lib" / PKG / "quad-gpebo"
    proc = subprocess.run([str(exe), "--help"], check=False, env=_installed_env(prefix),
                          cwd=prefix,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, f"quad-gpebo --help failed:\n{proc.stdout}\n{proc.stderr}"


def test_build_leaves_the_source_tree_alone(colcon_build):
    _, _, created = colcon_build
    assert created == set(), f"colcon build wrote into the source tree: {sorted(created)}"


def test_setuptools_metadata_dir_is_ignored_by_git():
    # `pip install -e .` writes quad_gpebo_control.egg-info next to setup.py.
    if shutil.which("git") is None or not (REPO_ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    proc = subprocess.run(["git", "check-ignore", "-q", f"{PKG}.egg-info"], check=False,
                          cwd=REPO_ROOT)
    assert proc.returncode == 0, f"{PKG}.egg-info is not in .gitignore"
