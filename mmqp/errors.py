"""The one error family of mmqp: every error raised on purpose derives from :class:`MmqpError`."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt


class MmqpError(Exception):
    """Base class of every error mmqp raises on purpose."""


class InvalidInputError(MmqpError, ValueError):
    """An argument has the wrong shape, is not finite, or is out of range."""


class UnknownNameError(MmqpError, KeyError):
    """A joint, body, site, scenario, solver or backend name does not exist."""

    def __str__(self) -> str:  # KeyError would quote the message; keep it readable.
        return str(self.args[0]) if self.args else ""


class ScenarioError(MmqpError, ValueError):
    """A scenario file is malformed: unknown key, wrong type or out-of-range value."""


class SolverError(MmqpError, RuntimeError):
    """A QP could not be solved; ``problem`` keeps the QP for debugging."""

    def __init__(self, message: str, problem: object | None = None) -> None:
        super().__init__(message)
        self.problem = problem


class RenderError(MmqpError, RuntimeError):
    """Offscreen rendering is not available on this machine."""


def unknown_name(kind: str, name: str, available: Iterable[str]) -> UnknownNameError:
    """Build the error for a missing name, listing the alternatives (mink's style)."""
    return UnknownNameError(
        f"{kind} '{name}' does not exist. Available {kind} names: {sorted(available)}"
    )


def as_vector(value: npt.ArrayLike, size: int | None, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size`` (any length if None)."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        array = value
    else:
        array = np.asarray(value, dtype=float)
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        expected = f"({size},)" if size is not None else "(n,)"
        raise InvalidInputError(f"{name} must have shape {expected}, got {array.shape}")
    # A finite sum means every element is finite (NaN and inf propagate); only when the sum
    # is not finite (or overflowed) is the element-wise check needed. Cheap in the hot loop.
    if not math.isfinite(float(array.sum())) and not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def as_points(value: npt.ArrayLike, name: str, dim: int = 3) -> np.ndarray:
    """Return ``value`` as a finite (n, dim) float array; an empty input gives (0, dim)."""
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        array = value
    else:
        array = np.asarray(value, dtype=float)
    if array.size == 0:
        return np.zeros((0, dim))
    if array.ndim == 1 and array.shape[0] == dim:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != dim:
        raise InvalidInputError(f"{name} must have shape (n, {dim}), got {array.shape}")
    if not math.isfinite(float(array.sum())) and not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def check_positive(value: float, name: str, unit: str = "") -> float:
    """Return ``value`` as float if finite and > 0, else raise naming it."""
    number = float(value)
    if not np.isfinite(number) or number <= 0.0:
        raise InvalidInputError(f"{name} must be a finite number > 0{unit}, got {value!r}")
    return number
