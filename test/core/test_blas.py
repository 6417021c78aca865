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


def test_a_users_setting_wins(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "4")
    before = list(blas._DONE)
    assert blas.single_threaded_blas() == before  # nothing new is touched
