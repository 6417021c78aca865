"""Our processes run numpy's OpenBLAS with one thread (quad_gpebo_control/blas.py)."""

from __future__ import annotations

import ctypes
import sys

import pytest

from quad_gpebo_control import blas

GETTERS = ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads64_",
           "openblas_get_num_threads")


def threads_of(path: str) -> int | None:
    lib = ctypes.CDLL(path)
    for name in GETTERS:
        getter = getattr(lib, name, None)
        if getter is not None:
            return getter()
    return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds OpenBLAS through /proc/self/maps (Linux)")
def test_every_loaded_openblas_is_set_to_one_thread(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    done = blas.single_threaded_blas()
    loaded = blas._loaded_openblas()
    assert loaded, "numpy's OpenBLAS is loaded once numpy is imported"
    assert set(loaded) <= set(done)
    assert [threads_of(p) for p in loaded] == [1] * len(loaded)


SETTERS = tuple(name.replace("_get_", "_set_") for name in GETTERS)


def set_threads(path: str, n: int) -> None:
    lib = ctypes.CDLL(path)
    for name in SETTERS:
        setter = getattr(lib, name, None)
        if setter is not None:
            setter.argtypes = (ctypes.c_int,)
            setter(n)
            return


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="finds OpenBLAS through /proc/self/maps (Linux)")
def test_a_users_setting_wins(monkeypatch):
    """With OPENBLAS_NUM_THREADS set, no library is touched, even one not set before (in any test order)."""
    import numpy  # noqa: F401  (loads numpy's OpenBLAS)

    loaded = blas._loaded_openblas()
    assert loaded
    before = [threads_of(p) for p in loaded]
    monkeypatch.setattr(blas, "_DONE", [])  # as in a fresh process: nothing set yet
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    for path in loaded:
        set_threads(path, 2)  # what the user's setting did at load
    try:
        assert blas.single_threaded_blas() == []
        assert [threads_of(p) for p in loaded] == [2] * len(loaded)
    finally:
        for path, n in zip(loaded, before, strict=True):
            set_threads(path, n)
