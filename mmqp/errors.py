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


class MissingDependencyError(MmqpError, RuntimeError):
    """The environment lacks something a command needs: a package, a display or a renderer.

    The message names what is missing and how to get it (the CLI's exit code 3).
    """


class RenderError(MissingDependencyError):
    """Offscreen rendering is not available on this machine (no OpenGL backend, no imageio)."""


def unknown_name(kind: str, name: str, available: Iterable[str]) -> UnknownNameError:
    """Build the error for a missing name, listing the alternatives (mink's style)."""
    return UnknownNameError(
        f"{kind} '{name}' does not exist. Available {kind} names: {sorted(available)}"
    )


def _short(value: object, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


#: numpy's float64 dtype: the input checks' fast path takes an array whose dtype is this one
#: (``is``: cheaper than ``==``; any other float64 dtype, e.g. an unpickled array's, takes the
#: general path, as correct and ~1 µs slower).
FLOAT64 = np.dtype(np.float64)


def _as_float_array(value: npt.ArrayLike, name: str, expected: str) -> np.ndarray:
    """``value`` as a float64 array, or an InvalidInputError naming ``name`` and ``expected``.

    Strings (also inside lists), ragged nested lists, None and other non-numeric input are
    refused here: numpy would raise a bare ValueError, or parse numeric strings silently.
    """
    if isinstance(value, np.ndarray) and value.dtype is FLOAT64:
        return value
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise InvalidInputError(
            f"{name} must be {expected} of numbers, got {_short(value)} (ragged or not numeric)"
        ) from exc
    if array.dtype.kind not in "iuf":  # strings, objects (ragged, None), booleans, complex
        raise InvalidInputError(f"{name} must be {expected} of numbers, got {_short(value)}")
    # (the messages are formed only on failure: repr of a large array costs ~0.3 ms)
    return array.astype(float, copy=False)


def all_finite(array: np.ndarray) -> bool:
    """Whether every entry of a float array is finite. A finite sum means every entry is (NaN
    and inf propagate); only a sum that is not finite (or overflowed) needs the entry-wise
    check. A small array is summed as Python floats (a tick's q and obstacles: cheaper than
    numpy's reduction), a larger one by ``np.add.reduce`` (``ndarray.sum`` without its Python
    wrapper)."""
    total = (
        sum(array.ravel().tolist()) if array.size <= 64 else float(np.add.reduce(array, axis=None))
    )
    return math.isfinite(total) or bool(np.all(np.isfinite(array)))


def as_vector(value: npt.ArrayLike, size: int | None, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size`` (any length if None)."""
    if isinstance(value, np.ndarray) and value.dtype is FLOAT64:  # the messages only if needed
        array = value
    else:
        array = _as_float_array(value, name, f"an array of shape {_vector_shape(size)}")
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        raise InvalidInputError(f"{name} must have shape {_vector_shape(size)}, got {array.shape}")
    if not all_finite(array):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def _vector_shape(size: int | None) -> str:
    return f"({size},)" if size is not None else "(n,)"


def as_points(value: npt.ArrayLike, name: str, dim: int = 3) -> np.ndarray:
    """Return ``value`` as a finite (n, dim) float array.

    An empty input with no width (``[]``, shape (0,)) or of width ``dim`` gives (0, dim); a
    single point of shape (dim,) gives (1, dim). Any other shape, e.g. (0, 5), is refused.
    """
    if isinstance(value, np.ndarray) and value.dtype is FLOAT64:  # the message only if needed
        array = value
    else:
        array = _as_float_array(value, name, f"an array of shape (n, {dim})")
    if array.ndim == 1 and array.shape[0] in (0, dim):
        array = array.reshape(-1, dim)
    if array.ndim != 2 or array.shape[1] != dim:
        raise InvalidInputError(f"{name} must have shape (n, {dim}), got {array.shape}")
    if not all_finite(array):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def as_finite(value: object, name: str) -> float:
    """Return ``value`` as a finite float, else raise naming it (strings, None, NaN refused)."""
    if type(value) is float and math.isfinite(value):  # the tick's t: no message to build
        return value
    if type(value) is np.float64 and math.isfinite(value):  # a t read from a log or an array
        return float(value)
    message = f"{name} must be a finite number, got {value!r}"
    if isinstance(value, str | bytes | bool) or value is None:
        raise InvalidInputError(message)
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(message) from exc
    if not math.isfinite(number):
        raise InvalidInputError(message)
    return number


def check_positive(value: float, name: str, unit: str = "") -> float:
    """Return ``value`` as float if finite and > 0, else raise naming it."""
    message = f"{name} must be a finite number > 0{unit}, got {value!r}"
    try:
        number = as_finite(value, name)
    except InvalidInputError:
        raise InvalidInputError(message) from None
    if number <= 0.0:
        raise InvalidInputError(message)
    return number
