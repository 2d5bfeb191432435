"""End-effector velocity task: J·Δq = ẋ_cmd·dt with the CLIK target of Eqs. (17)/(19) written once."""

from __future__ import annotations

from collections.abc import Sequence

import mink
import mujoco
import numpy as np
import numpy.typing as npt

from ..errors import unknown_name
from .velocity_task import VelocityTask


def clik_target(
    xdot_d: np.ndarray,
    gains: np.ndarray,
    error: np.ndarray,
    ee_repulsion: np.ndarray | Sequence[float],
) -> np.ndarray:
    r"""The commanded end-effector twist :math:`\dot x_d + K e + [a_e v_{rep} \hat d_{ee}; 0]`
    (a new array).

    Plain floats in numpy's order, (ẋ_d + k·e) + repulsion entry by entry: the same bits as
    ``xdot_d + gains * error`` then ``[:3] += ee_repulsion``, without numpy's calls on six
    entries.

    Args:
        xdot_d: (6,) float64 reference twist in [m/s, rad/s].
        gains: (6,) float64 diagonal of K in [1/s].
        error: (6,) float64 pose error e of Eq. (18) in [m, rad].
        ee_repulsion: (3,) the end-effector repulsion :math:`a_e v_{rep}\hat d_{ee}` in
            [m/s] (an array or three floats).
    """
    (x0, x1, x2, x3, x4, x5), (k0, k1, k2, k3, k4, k5), (e0, e1, e2, e3, e4, e5) = (
        xdot_d.tolist(),
        gains.tolist(),
        error.tolist(),
    )
    r0, r1, r2 = ee_repulsion.tolist() if isinstance(ee_repulsion, np.ndarray) else ee_repulsion
    return np.array(
        [
            x0 + k0 * e0 + r0,
            x1 + k1 * e1 + r1,
            x2 + k2 * e2 + r2,
            x3 + k3 * e3,
            x4 + k4 * e4,
            x5 + k5 * e5,
        ]
    )


class EndEffectorTask(VelocityTask):
    r"""Track a commanded end-effector twist: :math:`J(q)\,\Delta q = \dot x_{cmd}\,dt`.

    ``components="pose"`` has 6 rows (linear then angular velocity, world frame);
    ``"position"`` the 3 linear rows (the :math:`J_p` of Eq. 19).

    Args:
        model: MuJoCo model.
        site: Name of the end-effector site.
        components: ``"pose"`` or ``"position"``.
        cost: Cost of every row, in [s/m] (linear) and [s/rad] (angular) per unit of dt.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        site: str,
        components: str = "pose",
        cost: npt.ArrayLike = 1.0,
    ) -> None:
        if components not in ("pose", "position"):
            raise ValueError(f"components must be 'pose' or 'position', got {components!r}")
        super().__init__(6 if components == "pose" else 3, cost)
        self.site_id = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site))
        if self.site_id < 0:
            names = [model.site(i).name for i in range(model.nsite)]
            raise unknown_name("site", site, names)
        self._jac = np.zeros((6, model.nv))
        self._jac_p, self._jac_r = self._jac[:3], self._jac[3:]  # MuJoCo writes these views

    def set_clik(
        self, xdot_d: np.ndarray, gains: np.ndarray, error: np.ndarray, ee_repulsion: np.ndarray
    ) -> None:
        """Target :func:`clik_target` (the first ``rows`` components)."""
        self.set_velocity(clik_target(xdot_d, gains, error, ee_repulsion)[: self.rows])

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """(rows, nv) site Jacobian in the model's velocity coordinates (a new array)."""
        if self.rows == 6:
            mujoco.mj_jacSite(
                configuration.model, configuration.data, self._jac_p, self._jac_r, self.site_id
            )
            return self._jac.copy()
        # The linear rows alone (MuJoCo computes them as with the angular ones).
        mujoco.mj_jacSite(configuration.model, configuration.data, self._jac_p, None, self.site_id)
        return self._jac_p.copy()
