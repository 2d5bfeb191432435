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


def _as_float_array(value: npt.ArrayLike, name: str, expected: str) -> np.ndarray:
    """``value`` as a float64 array, or an InvalidInputError naming ``name`` and ``expected``.

    Strings (also inside lists), ragged nested lists, None and other non-numeric input are
    refused here: numpy would raise a bare ValueError, or parse numeric strings silently.
    """
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return value
    message = f"{name} must be {expected} of numbers, got {_short(value)}"
    try:
        array = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested lists
        raise InvalidInputError(f"{message} (ragged or not numeric)") from exc
    if array.dtype.kind not in "iuf":  # strings, objects (ragged, None), booleans, complex
        raise InvalidInputError(message)
    return array.astype(float, copy=False)


def all_finite(array: np.ndarray) -> bool:
    """Whether every entry of a float array is finite. A finite sum means every entry is (NaN
    and inf propagate); only a sum that is not finite (or overflowed) needs the entry-wise
    check. ``np.add.reduce`` is ``ndarray.sum`` without its Python wrapper: cheap in the tick."""
    return math.isfinite(float(np.add.reduce(array, axis=None))) or bool(np.all(np.isfinite(array)))


def as_vector(value: npt.ArrayLike, size: int | None, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size`` (any length if None)."""
    expected = f"({size},)" if size is not None else "(n,)"
    array = _as_float_array(value, name, f"an array of shape {expected}")
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        raise InvalidInputError(f"{name} must have shape {expected}, got {array.shape}")
    if not all_finite(array):
        raise InvalidInputError(f"{name} must be finite, got {array}")
    return array


def as_points(value: npt.ArrayLike, name: str, dim: int = 3) -> np.ndarray:
    """Return ``value`` as a finite (n, dim) float array.

    An empty input with no width (``[]``, shape (0,)) or of width ``dim`` gives (0, dim); a
    single point of shape (dim,) gives (1, dim). Any other shape, e.g. (0, 5), is refused.
    """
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
