"""The compiled kernels' common settings: numba, cached on disk, and their input types."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba


def array_in(ndim: int, dtype: numba.types.Type = numba.float64) -> numba.types.Array:
    """numba's type of an input array: any layout, read-only or not (nothing is written)."""
    return numba.types.Array(dtype, ndim, "A", readonly=True)


def kernel(signature: Any) -> Callable[[Callable[..., Any]], Any]:
    """``numba.njit`` with an explicit signature (compiled on import, not on the first tick),
    cached on disk (compiled once per install) and without the GIL."""
    return numba.njit(signature, cache=True, nogil=True)
