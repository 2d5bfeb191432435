"""The W metric of Eq. (21) as a mink damping task: ½·s²·‖u‖²_W on the non-holonomic subspace."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import numpy.typing as npt


class MetricTask(mink.DampingTask):
    r"""½·s²·ΔqᵀW_qΔq with W_q = diag(w_mp, w_mp, w_mp, w_a …) over (x, y, θ, q_arm).

    On the non-holonomic subspace :math:`\Delta q = S u\,dt` this is
    :math:`\tfrac12 s^2 \|u\|_W^2 dt^2` (cos² + sin² = 1), the weighted norm of Eq. (20), and
    it is positive definite in Δq as every backend needs.

    Args:
        model: MuJoCo model (nv = 3 + n_arm).
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        super().__init__(model, np.ones(model.nv))
        # Its error is zero: any gain gives the same rows (mink's 0), 1 spares a product a tick.
        self.gain = 1.0
        self.weights_u = np.ones(model.nv - 1)
        self._zeros = np.zeros(model.nv)
        self._identity = np.eye(model.nv)
        self._zeros.setflags(write=False)
        self._identity.setflags(write=False)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        """Zero (no reference to chase), as mink's ``DampingTask``; a read-only buffer."""
        return self._zeros

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """The identity (nv × nv), as mink's ``DampingTask`` without a free joint; read-only."""
        return self._identity

    def set_weights(self, weights_u: npt.ArrayLike, scale: float = 1.0) -> None:
        """The diagonal of W over u = [v, ω, q̇] (> 0) and the scale s (≥ 0)."""
        w = np.asarray(weights_u, dtype=float)
        if w.shape != self.weights_u.shape or not np.all(w > 0.0) or not scale >= 0.0:
            raise mink.exceptions.TaskDefinitionError(
                f"MetricTask: weights must be a positive ({self.weights_u.size},) vector and "
                f"scale >= 0, got {weights_u!r}, {scale!r}"
            )
        self.weights_u = w
        self.set_cost(metric_cost(w, scale))

    def _assign_weights(self, weights_u: np.ndarray, scale: float) -> None:
        """:meth:`set_weights` for the controller's own values, unchecked: a positive (nu,)
        float64 array (kept, not copied) and a scale ≥ 0. Values from outside mmqp go through
        :meth:`set_weights`."""
        self.weights_u = weights_u
        self.cost[: self.k] = metric_cost(weights_u, scale)


def metric_cost(weights_u: np.ndarray, scale: float) -> np.ndarray:
    """Costs over Δq (nv,) of the metric: ``scale·sqrt(W_q)``, x, y and yaw sharing w_mp."""
    return scale * np.sqrt(np.concatenate([weights_u[:1], weights_u]))
