"""Where numba keeps this package's compiled kernels: one cache per source *content*, shared by every copy.

numba's own locators key the on-disk cache by the source file's absolute
directory (``__pycache__`` beside it, or a hashed path under
``NUMBA_CACHE_DIR``). Every copy of the package then compiles afresh: a
colcon install, each workspace the launch checker builds, a second clone.
The first start of each node would pay the full compile (10-40 s here).

:class:`SharedCacheLocator` keys the cache by the file's name and the SHA-256
of the content of every package file it compiles, under
``$XDG_CACHE_HOME/quad_gpebo_control/numba`` (``~/.cache/...`` by default);
identical sources share one entry wherever they are installed.

Callees in other files
----------------------
A kernel's cache entry holds the machine code of everything it calls, the
functions of other files included (the core's equations that
:mod:`quad_gpebo_control.kernels` compiles). numba's own check of an entry,
the "source stamp", looks at the kernel's file only, so an edited callee in
another file would load the caller's stale machine code. The key here is
therefore the digest of the file's *import closure* (:func:`source_closure`):
the file and every file of the same source tree it imports, directly or
through other such files (lazy imports included). A callee can only be
reached through an import, so any edit of a callee changes the caller's key
and the caller compiles afresh; the source stamp is that digest too. An edit of
a file a kernel imports without calling also recompiles it (a few seconds,
never a stale entry).

``make setup`` warms the cache (``python -m quad_sim.cli.warm --warm``).
Only files of this package (``quad_gpebo_control``, ``quad_sim``) use it.
``NUMBA_CACHE_DIR`` set by the user wins (numba's own locator then applies),
and an unwritable cache directory falls back to numba's default chain.
Import this module before any ``@njit(cache=True)`` function is defined.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os
from pathlib import Path

from numba.core import config
from numba.core.caching import CacheImpl, _CacheLocator, _SourceFileBackedLocatorMixin

__all__ = ["SharedCacheLocator", "cache_root", "source_closure", "closure_digest"]

_PACKAGE_DIRS = tuple(str(Path(__file__).resolve().parents[2] / name) + os.sep
                      for name in ("quad_gpebo_control", "quad_sim"))


def cache_root() -> Path:
    """The directory of the shared cache (``$XDG_CACHE_HOME`` or ``~/.cache``, then ``quad_gpebo_control/numba``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "quad_gpebo_control" / "numba"


def _tree_root(path: Path) -> Path:
    """The directory holding ``path``'s top-level package (the first parent without ``__init__.py``)."""
    root = path.parent
    while (root / "__init__.py").is_file():
        root = root.parent
    return root


def _module_files(root: Path, module: str) -> list[Path]:
    """The files under ``root`` that importing ``module`` runs: each package's ``__init__.py``, then the module."""
    parts = module.split(".") if module else []
    files = []
    for i in range(1, len(parts) + 1):
        base = root.joinpath(*parts[:i])
        if (base / "__init__.py").is_file():
            files.append(base / "__init__.py")
        elif i == len(parts) and base.with_suffix(".py").is_file():
            files.append(base.with_suffix(".py"))
        else:
            break
    return files


def _imports(path: Path, root: Path) -> frozenset[Path]:
    """Files under ``root`` that ``path`` imports (every ``import`` statement, lazy ones included).

    Parsed once per process and file version (memoised on the file's mtime and size): every kernel of a file
    asks for the same closure, and a node's start would otherwise parse each file of the package once per
    kernel (~2 s of CPU per node start, measured with cProfile).
    """
    stat = path.stat()
    return _parsed_imports(path, root, stat.st_mtime_ns, stat.st_size)


@functools.lru_cache(maxsize=None)
def _parsed_imports(path: Path, root: Path, mtime_ns: int, size: int) -> frozenset[Path]:
    """:func:`_imports` of one version of ``path`` (``mtime_ns`` and ``size`` are the memo's key only)."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    package = parts[:-1]
    found: set[Path] = set()
    for node in ast.walk(ast.parse(path.read_bytes(), filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.update(_module_files(root, alias.name))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.update(_module_files(root, target))
            for alias in node.names:  # "from pkg import module" runs pkg/module.py
                found.update(_module_files(root, f"{target}.{alias.name}" if target else alias.name))
    return frozenset(found)


@functools.lru_cache(maxsize=None)
def source_closure(py_file: str) -> tuple[Path, ...]:
    """``py_file`` and every file of its source tree it imports, directly or through them (sorted).

    The source tree is the directory above ``py_file``'s top-level package;
    modules outside it (numpy, numba, the standard library) are not followed.
    """
    start = Path(py_file).resolve()
    root = _tree_root(start)
    seen, todo = {start}, [start]
    while todo:
        for dep in _imports(todo.pop(), root):
            dep = dep.resolve()
            if dep not in seen:
                seen.add(dep)
                todo.append(dep)
    return tuple(sorted(seen))


def closure_digest(py_file: str) -> str:
    """SHA-256 (hex, 16 digits) of the paths (relative to the tree) and contents of :func:`source_closure`.

    Memoised per process on the closure's files' mtimes and sizes (each kernel of a file asks again)."""
    files = source_closure(py_file)
    stamps = tuple((f, st.st_mtime_ns, st.st_size) for f, st in ((f, f.stat()) for f in files))
    return _digest(py_file, stamps)


@functools.lru_cache(maxsize=None)
def _digest(py_file: str, stamps: tuple) -> str:
    """:func:`closure_digest` of one version of the closure (``stamps``: (path, mtime_ns, size) per file)."""
    files = [f for f, _, _ in stamps]
    root = _tree_root(Path(py_file).resolve())
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(root)).encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()[:16]


class SharedCacheLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """numba cache locator: ``cache_root() / <file stem>-<closure_digest(file)>``; the source stamp is the digest."""

    def __init__(self, py_func, py_file: str):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._digest = closure_digest(py_file)
        self._cache_path = str(cache_root() / f"{Path(py_file).stem}-{self._digest}")

    def get_cache_path(self) -> str:
        return self._cache_path

    def get_source_stamp(self):
        """The closure's digest (numba's default, the file's mtime and size, would miss an edited callee and
        tell identical copies apart)."""
        return self._digest

    @classmethod
    def from_function(cls, py_func, py_file: str):
        if config.CACHE_DIR or not os.path.abspath(py_file).startswith(_PACKAGE_DIRS):
            return None
        return super().from_function(py_func, py_file)


if SharedCacheLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, SharedCacheLocator)
