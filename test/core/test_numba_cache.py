"""The shared numba cache: keyed by the sources a kernel compiles, so an edited callee recompiles its callers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from quad_gpebo_control.kernels import numba_cache

REPO = Path(__file__).resolve().parents[2]

CALLER = """\
from quad_gpebo_control.kernels import numba_cache  # noqa: F401
from numba import njit
from numba.extending import register_jitable

from . import callee

register_jitable(callee.shift)


@njit(cache=True)
def twice_shifted(x):
    return 2.0 * callee.shift(x)
"""

RUN = """\
import json, os, sys
from quad_gpebo_control.kernels import numba_cache
numba_cache._PACKAGE_DIRS = (sys.argv[1],)
sys.path.insert(0, os.path.dirname(sys.argv[1].rstrip(os.sep)))
from tmp_kernels.caller import twice_shifted
value = twice_shifted(1.0)
stats = twice_shifted.stats
print(json.dumps({"value": value, "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values())}))
"""


def _package(root: Path, shift: float) -> Path:
    pkg = root / "tmp_kernels"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(CALLER)
    (pkg / "callee.py").write_text(f"def shift(x):\n    return x + {shift!r}\n")
    return pkg


def _run(pkg: Path, cache: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(cache), PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", RUN, str(pkg) + os.sep], env=env, capture_output=True, text=True,
                         timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_an_edited_callee_in_another_file_recompiles_its_caller(tmp_path):
    """The caller's entry is reused while nothing changes; an edit of the callee's file (not the caller's) gives
    the new value, compiled afresh (numba's own stamp looks at the caller's file only: it would load 4.0)."""
    pkg = _package(tmp_path, 1.0)
    cache = tmp_path / "cache"
    first = _run(pkg, cache)
    assert (first["value"], first["misses"], first["hits"]) == (4.0, 1, 0)
    again = _run(pkg, cache)
    assert (again["value"], again["misses"], again["hits"]) == (4.0, 0, 1)
    _package(tmp_path, 2.0)  # the callee only
    edited = _run(pkg, cache)
    assert (edited["value"], edited["misses"], edited["hits"]) == (6.0, 1, 0)


def test_the_closure_follows_imports_lazy_and_relative_and_stops_at_the_tree(tmp_path):
    pkg = tmp_path / "tree"
    (pkg / "sub").mkdir(parents=True)
    for name in ("__init__.py", "sub/__init__.py"):
        (pkg / name).write_text("")
    (pkg / "a.py").write_text("import numpy\nfrom .sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..c import g\n    return g\n")
    (pkg / "c.py").write_text("import math\ng = math.pi\n")
    (pkg / "unused.py").write_text("x = 1\n")
    closure = numba_cache.source_closure(str(pkg / "a.py"))
    assert [p.relative_to(tmp_path).as_posix() for p in closure] == [
        "tree/__init__.py", "tree/a.py", "tree/c.py", "tree/sub/__init__.py", "tree/sub/b.py"]


def test_the_memoised_digest_follows_an_edit_in_the_same_process(tmp_path):
    """The per-process memo (each kernel of a file asks for the same digest) is keyed on the files' versions."""
    pkg = tmp_path / "tree"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("x = 1\n")
    first = numba_cache.closure_digest(str(pkg / "a.py"))
    assert numba_cache.closure_digest(str(pkg / "a.py")) == first
    (pkg / "b.py").write_text("x = 22\n")  # the callee's file only
    assert numba_cache.closure_digest(str(pkg / "a.py")) != first


def test_the_kernels_key_covers_the_core_files_they_compile():
    closure = {p.relative_to(REPO).as_posix() for p in numba_cache.source_closure(
        str(REPO / "quad_gpebo_control" / "kernels" / "core.py"))}
    assert {"quad_gpebo_control/kernels/core.py", "quad_gpebo_control/kernels/libm.py",
            "quad_gpebo_control/kernels/__init__.py"} <= closure
