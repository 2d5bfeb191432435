"""What a solver returns for one tick: u, a typed status, the reason of any fallback and the residuals."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import numpy as np


class Status(StrEnum):
    """The outcome of a tick (str-valued: JSON, logs and ``status == "ok"`` keep the names).

    Attributes:
        OK: The solver's own law or primary QP, as specified.
        SATURATED: Closed form: a component was clipped to its limit (the paper's saturation).
        STOP: Closed form and qp_equivalent: a distance fell below r_min, the command is zero.
        HOLD_RELAXED: qp, null_space: the end-effector hold and the constraints could not
            both be met; the hold became a heavy soft task.
        EXITS_RELAXED: qp: the dampers could not all hold; the exit pairs alone (the base
            out of a lane, from under a load, a part out of a squeeze) were relaxed, each by
            the least slack, every braking damper and self-collision row held.
        DAMPERS_RELAXED: qp: the dampers could not all hold even with the exits relaxed;
            each was relaxed by the least slack (one per damper, heavily weighted), so that
            every close part is still pushed away as far as the limits allow.
        FALLBACK_STOP: Every QP failed, or the command was not finite or above a limit; the
            command brakes from the previous one at the acceleration limits (qp mode), or is
            zero (the other modes).
    """

    OK = "ok"
    SATURATED = "saturated"
    STOP = "stop"
    HOLD_RELAXED = "hold_relaxed"
    EXITS_RELAXED = "exits_relaxed"
    DAMPERS_RELAXED = "dampers_relaxed"
    FALLBACK_STOP = "fallback_stop"

    @property
    def code(self) -> int:
        """Integer code of the status in ``log["status"]`` (0 … 6, in declaration order)."""
        return _CODES[self]


_CODES = {status: i for i, status in enumerate(Status)}


class Residuals(NamedTuple):
    """How well the returned command meets the tick's constraints (0 for the closed form).

    Attributes:
        lateral: ``|J_nh(θ)·S(θ)·u|``, the base's lateral velocity of the command in [m/s],
            computed from the returned u with the non-holonomic task's own row.
        equality: Largest ``|A u − b|`` of the QP's equality rows, in the rows' units.
        inequality: Largest violation ``max(G u − h, 0)`` of the QP's inequality rows.
    """

    lateral: float = 0.0
    equality: float = 0.0
    inequality: float = 0.0


#: The zero residuals (a NamedTuple: immutable, one shared default rather than one a tick).
NO_RESIDUALS = Residuals()


@dataclass(slots=True)
class Solution:
    """One solver's answer for a tick, before the controller's guard.

    Attributes:
        u: (nu,) command ``[v, ω, q̇]``.
        status: The outcome.
        reason: Why a fallback, a retry or a refinement was taken; empty otherwise.
        residuals: The command's constraint residuals.
        n_dampers: Dampers in the tick's QP (qp mode).
        damper_slack: Largest relaxation of a damper bound in [m/s] (qp mode; 0 when every
            damper holds as written).
        backend_s: Wall time of the tick's QP solves in the backend in [s] (qp mode; 0 for
            the others, whose solves count as the solver's own work).
    """

    u: np.ndarray
    status: Status
    reason: str = ""
    residuals: Residuals = NO_RESIDUALS
    n_dampers: int = 0
    damper_slack: float = 0.0
    backend_s: float = 0.0
