"""OpenBLAS thread control: one thread for the map's many small matrix operations.

Pure ctypes (never imports bpy).  Used by core/map/motion_map.py around the fit and the map's queries,
and by the Blender training job around its worker thread.  Linux only: it finds the loaded OpenBLAS
libraries in /proc/self/maps; elsewhere it leaves the thread settings alone.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

_BLAS_PREFIXES = ("openblas_", "scipy_openblas_")
_BLAS_SUFFIXES = ("64_", "")


_controls_cache: list[tuple[Any, Any]] | None = None


def _openblas_controls() -> list[tuple[Any, Any]]:
    """(get_num_threads, set_num_threads) of every OpenBLAS loaded in this process (numpy's and
    scipy's each bundle one; found once, libraries do not go away).  Linux only (it reads
    /proc/self/maps); elsewhere an empty list and the thread settings are left alone."""
    global _controls_cache
    if _controls_cache is None:
        _controls_cache = _find_openblas()
    return _controls_cache


def _find_openblas() -> list[tuple[Any, Any]]:
    import ctypes

    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = sorted({line.split()[-1] for line in fh
                            if "openblas" in line.rsplit("/", 1)[-1].lower() and "/" in line})
    except OSError:
        return []
    out = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix in _BLAS_PREFIXES:
            for suffix in _BLAS_SUFFIXES:
                get = getattr(lib, f"{prefix}get_num_threads{suffix}", None)
                put = getattr(lib, f"{prefix}set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    get.restype = ctypes.c_int
                    put.argtypes = [ctypes.c_int]
                    out.append((get, put))
                    break
            else:
                continue
            break
    return out


def limit_blas_threads(n: int = 1) -> Callable[[], None]:
    """Limit every loaded OpenBLAS to ``n`` threads; returns a function that restores them.

    Why: the fit is a long chain of small (N x N, N ~ 100) matrix operations.  With two BLAS
    threads on a busy 2-core machine each one waits for a core, and the same fit took 10-16 s
    instead of 0.2 s (benchmarks/results/map.md); a second BLAS thread also changes the rounding
    and hence the map.  One thread makes training fast, and the map the same for a seed whatever
    the core count.  Call it (and the restore) from one thread while no other thread is in BLAS:
    ``train_map`` does it around the fit, the Blender job on the main thread around its worker.
    """
    controls = _openblas_controls()
    before = []
    for get, put in controls:
        try:
            before.append((put, int(get())))
            put(int(n))
        except Exception:  # pragma: no cover - an exotic build
            continue

    def restore() -> None:
        for put, value in before:
            put(value)

    return restore


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """``with single_blas_thread(): ...`` -- limit_blas_threads(1) for the block, then restore.

    The map's queries use it too (the 150 x 150 variance grid took 190 ms instead of 4 ms with two
    BLAS threads on the busy machine); its cost is a few foreign calls (microseconds)."""
    restore = limit_blas_threads(1)
    try:
        yield
    finally:
        restore()
