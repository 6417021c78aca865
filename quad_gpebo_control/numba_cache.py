"""Where numba keeps this package's compiled kernels: one cache per source *content*, shared by every copy.

numba's own locators key the on-disk cache by the source file's absolute
directory (``__pycache__`` beside it, or a hashed path under
``NUMBA_CACHE_DIR``). Every copy of the package then compiles afresh: a
colcon install, each workspace the launch checker builds, a second clone.
The first start of each node would pay the full compile (10-40 s here).

:class:`SharedCacheLocator` keys the cache by the file's name and the SHA-256
of its content instead, under ``$XDG_CACHE_HOME/quad_gpebo_control/numba``
(``~/.cache/...`` by default). numba already checks a cache entry against a
hash of the source (its "source stamp"), so an edited file never loads stale
machine code; identical files share one entry wherever they are installed.
``make setup`` warms it (``python -m quad_gpebo_control.kernels --warm``).

Only files of this package (``quad_gpebo_control``, ``quad_sim``) use it.
``NUMBA_CACHE_DIR`` set by the user wins (numba's own locator then applies),
and an unwritable cache directory falls back to numba's default chain.
Import this module before any ``@njit(cache=True)`` function is defined.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from numba.core import config
from numba.core.caching import CacheImpl, _CacheLocator, _SourceFileBackedLocatorMixin

__all__ = ["SharedCacheLocator", "cache_root"]

_PACKAGE_DIRS = tuple(str(Path(__file__).resolve().parents[1] / name) + os.sep
                      for name in ("quad_gpebo_control", "quad_sim"))


def cache_root() -> Path:
    """The directory of the shared cache (``$XDG_CACHE_HOME`` or ``~/.cache``, then ``quad_gpebo_control/numba``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "quad_gpebo_control" / "numba"


class SharedCacheLocator(_SourceFileBackedLocatorMixin, _CacheLocator):
    """numba cache locator: ``cache_root() / <file stem>-<sha256(content)[:16]>``."""

    def __init__(self, py_func, py_file: str):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        digest = hashlib.sha256(Path(py_file).read_bytes()).hexdigest()[:16]
        self._cache_path = str(cache_root() / f"{Path(py_file).stem}-{digest}")

    def get_cache_path(self) -> str:
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file: str):
        if config.CACHE_DIR or not os.path.abspath(py_file).startswith(_PACKAGE_DIRS):
            return None
        return super().from_function(py_func, py_file)


if SharedCacheLocator not in CacheImpl._locator_classes:
    CacheImpl._locator_classes.insert(0, SharedCacheLocator)
