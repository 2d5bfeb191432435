"""The compiled kernels' common settings: numba, cached on disk, and their input types."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any

import numba

#: Printed once per process, to stderr, before the first kernel that is not in numba's cache
#: is compiled (a fresh install: every kernel, for up to a minute on a slow machine).
COMPILE_NOTICE = (
    "mmqp: compiling the control tick's kernels (once per install; they are cached on disk)"
)
_noticed = False


def array_in(ndim: int, dtype: numba.types.Type = numba.float64) -> numba.types.Array:
    """numba's type of an input array: any layout, read-only or not (nothing is written)."""
    return numba.types.Array(dtype, ndim, "A", readonly=True)


def kernel(signature: Any) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit`` with an explicit signature (compiled on import, not on the first tick),
    cached on disk (compiled once per install) and without the GIL; the first compilation a
    process makes prints :data:`COMPILE_NOTICE`."""

    def decorate(func: Callable[..., Any]) -> Any:
        global _noticed
        if not _noticed and not is_cached(func):
            print(COMPILE_NOTICE, file=sys.stderr, flush=True)
            _noticed = True
        return numba.njit(signature, cache=True, nogil=True)(func)

    return decorate


def is_cached(func: Callable[..., Any]) -> bool:
    """Whether numba's on-disk cache has an index for ``func`` (True when that cannot be told:
    the check reads numba's internals and never fails an import)."""
    try:
        from numba.core.caching import FunctionCache

        return os.path.exists(FunctionCache(func)._cache_file._index_path)
    except Exception:  # numba's internals may change: no notice then
        return True
