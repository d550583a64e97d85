"""Run numpy's OpenBLAS on one thread while a fit runs.

The estimators multiply thin matrices (K×3 by 3×N) where a second BLAS thread buys
nothing and, on a busy 2-core machine, costs 10× in spin-waiting. Both numpy's and
scipy's bundled OpenBLAS export ``*_set_num_threads``; this finds the loaded copies via
/proc/self/maps (Linux) and does nothing where that is not possible.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import ParamSpec, TypeVar

P = ParamSpec("P")
R = TypeVar("R")

_NAMES = ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
          "openblas_set_num_threads64_", "openblas_set_num_threads")
_GETTERS = tuple(n.replace("set_", "get_") for n in _NAMES)


@functools.cache
def _openblas_libs() -> list[tuple[ctypes.CDLL, str, str]]:
    maps = Path("/proc/self/maps")
    if not maps.exists():
        return []
    paths = sorted({line.split()[-1] for line in maps.read_text().splitlines()
                    if "openblas" in line.lower() and ".so" in line.split()[-1]})
    out = []
    for p in paths:
        try:
            lib = ctypes.CDLL(p)
        except OSError:
            continue
        for setter, getter in zip(_NAMES, _GETTERS, strict=True):
            if hasattr(lib, setter) and hasattr(lib, getter):
                out.append((lib, setter, getter))
                break
    return out


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Limit OpenBLAS to one thread inside the block; restore the previous count after."""
    libs = _openblas_libs()
    before = [int(getattr(lib, g)()) for lib, _, g in libs]
    try:
        for lib, s, _ in libs:
            getattr(lib, s)(1)
        yield
    finally:
        for (lib, s, _), n in zip(libs, before, strict=True):
            getattr(lib, s)(n)


def one_blas_thread(fn: Callable[P, R]) -> Callable[P, R]:
    """Decorator form of :func:`single_blas_thread`."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with single_blas_thread():
            return fn(*args, **kwargs)

    return wrapper
