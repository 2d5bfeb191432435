"""Controller parameters: the paper's Table 2 defaults and the per-scenario gains, weights and zones."""

from __future__ import annotations

import functools
from dataclasses import dataclass, fields

import numpy as np

from .errors import InvalidInputError

AVOIDANCE_MODES = ("additive", "null_space")
BASE_AVOIDANCE_MODES = ("rotation", "translation_rotation")
KANAYAMA_FORMS = ("paper", "original")


@dataclass(frozen=True)
class Params:
    """All controller parameters, SI units (angles in rad unless the name says deg).

    Defaults are the paper's Table 2; gains k_ep, k_er and the weights are per scenario.
    """

    r_inf: float = 0.10  #: r_min for slow obstacles [m]
    r_sup: float = 0.13  #: r_min for fast obstacles [m]
    v_inf: float = 0.1  #: obstacle speed below which r_min = r_inf [m/s]
    v_sup: float = 0.5  #: obstacle speed above which r_min = r_sup [m/s]
    lambda_max: float = 1e-3  #: largest DLS damping λ_max (Eq. 12)
    epsilon: float = 1e-3  #: singular-value threshold ε (Eq. 12)
    k_path: float = 5.0  #: curvature parameter k of the base path (Eq. 5) [m]
    qdot_max: float = np.pi / 2  #: arm joint speed limit [rad/s]
    v_max: float = 0.5  #: base forward speed limit [m/s]
    omega_max: float = np.pi / 2  #: base yaw-rate limit [rad/s]
    v_rep: float = 1.0  #: repulsive speed magnitude [m/s]
    k_x: float = 2.0  #: Kanayama gain [1/s]
    k_y: float = 2.0  #: Kanayama gain [rad/m²]
    k_theta: float = 0.5  #: Kanayama gain [rad/s]
    kanayama: str = "paper"  #: "paper" (Eq. 8 as printed) or "original"
    alpha_mp_deg: float = 40.0  #: angle of the pointed footprint front [deg] (Eq. 10)
    pointed: bool = True  #: five-segment pointed footprint (Fig. 2b) or rectangle (Fig. 2a)
    base_avoidance: str = (
        "rotation"  #: zone 1: "rotation" (Eq. 9) or "translation_rotation" (Eq. 7)
    )
    k_ep: float = 1.0  #: CLIK position gain [1/s]
    k_er: float = 2.0  #: CLIK orientation gain [1/s]
    w_mp: float = 1.0  #: weight of the base velocities (Eq. 21), zone 3 / no zones
    w_a: float = 1.0  #: weight of the arm velocities (Eq. 21), zone 3 / no zones
    avoidance: str = "additive"  #: "additive" or "null_space" (Eq. 19)
    zones: bool = False  #: the three-zone schedule of Section 3.3
    zone1_distance: float = 3.0  #: d_t above which only the base moves [m]
    zone2_distance: float = 1.5  #: d_t above which the base has priority [m]
    zone2_w_mp: float = 1e-3  #: base weight in zone 2
    zone2_w_a: float = 1e3  #: arm weight in zone 2
    #: Drive-wheel speed limit ``|ω_l|``, ``|ω_r|`` [rad/s] (QP modes): the MiR100's 1.5 m/s top speed
    #: (datasheet) over its 0.0625 m wheel radius.
    wheel_speed_max: float = 24.0
    #: Base forward acceleration limit [m/s²] (qp mode, hard). MiR publishes no acceleration
    #: for the MiR100; 1.0 m/s² is the ceiling the safety issue allows where none is published.
    v_dot_max: float = 1.0
    #: Base yaw acceleration limit [rad/s²] (qp mode, hard; unpublished for the MiR100, so the
    #: 2.0 rad/s² ceiling).
    omega_dot_max: float = 2.0
    #: Arm joint acceleration limit [rad/s²] (qp mode, hard): the value of Universal Robots'
    #: ROS MoveIt configuration (``joint_limits.yaml`` of ``ur_moveit_config``).
    qddot_max: float = 10.0
    #: Share of a point's largest deceleration along a damper's normal that the braking-aware
    #: dampers plan with (qp mode), in (0, 1]: the rest is left for the tasks.
    braking_share: float = 0.5
    #: Half-width of the band around each zone boundary over which the qp mode blends the
    #: zones' terms [m] (the closed form keeps the paper's hard switch).
    zone_blend: float = 0.25
    #: Self-collision dampers between non-adjacent parts of the arm and the base (qp mode).
    self_collision: bool = True
    #: Least surface distance kept between those parts [m] (their collision geoms' surfaces).
    self_r_min: float = 0.05
    #: Surface distance [m] at which a self-collision pair's damper band reaches ξ (the band
    #: ξ·(d − r_min)/(r − r_min); beyond it the braking curve limits the approach): 2·r_min,
    #: as the obstacles' r sits close to their r_min, so that parts approaching slowly are
    #: not held back far from each other.
    self_r: float = 0.1

    def __post_init__(self) -> None:
        positive = [f.name for f in fields(self) if f.type in ("float", float)]
        for name in positive:
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise InvalidInputError(
                    f"parameter {name} must be a finite number > 0, got {value!r}"
                )
        if self.avoidance not in AVOIDANCE_MODES:
            raise InvalidInputError(
                f"avoidance must be one of {list(AVOIDANCE_MODES)}, got {self.avoidance!r}"
            )
        if self.base_avoidance not in BASE_AVOIDANCE_MODES:
            raise InvalidInputError(
                f"base_avoidance must be one of {list(BASE_AVOIDANCE_MODES)}, got "
                f"{self.base_avoidance!r}"
            )
        if self.kanayama not in KANAYAMA_FORMS:
            raise InvalidInputError(
                f"kanayama must be one of {list(KANAYAMA_FORMS)}, got {self.kanayama!r}"
            )
        if not self.braking_share <= 1.0:
            raise InvalidInputError(f"braking_share = {self.braking_share} must lie in (0, 1]")
        if not self.r_inf <= self.r_sup:
            raise InvalidInputError(f"r_inf = {self.r_inf} must be <= r_sup = {self.r_sup}")
        if not self.self_r_min < self.self_r:
            raise InvalidInputError(
                f"self_r_min = {self.self_r_min} m must be < self_r = {self.self_r} m"
            )
        if not self.v_inf < self.v_sup:
            raise InvalidInputError(f"v_inf = {self.v_inf} must be < v_sup = {self.v_sup}")
        if not 2.0 * self.zone_blend < self.zone1_distance - self.zone2_distance:
            raise InvalidInputError(
                f"zone_blend = {self.zone_blend} m must be < half the gap between the zone "
                f"boundaries, ({self.zone1_distance} − {self.zone2_distance})/2 m"
            )
        if not self.zone2_distance < self.zone1_distance:
            raise InvalidInputError(
                f"zone2_distance = {self.zone2_distance} m must be < zone1_distance = "
                f"{self.zone1_distance} m"
            )

    @functools.cached_property
    def alpha_mp(self) -> float:
        """α_mp in [rad]."""
        return float(np.radians(self.alpha_mp_deg))

    def u_max(self, n_arm: int) -> np.ndarray:
        """(n_arm + 2,) limits of ``|u|``: ``[v_max, ω_max, q̇_max …]`` in [m/s, rad/s, rad/s …]
        (read-only: computed once per n_arm, read every tick)."""
        return self._per_arm("u_max", n_arm, (self.v_max, self.omega_max, self.qdot_max))

    def u_dot_max(self, n_arm: int) -> np.ndarray:
        """(n_arm + 2,) acceleration limits ``[v̇_max, ω̇_max, q̈_max …]`` in [m/s², rad/s², rad/s² …]
        (read-only, as :meth:`u_max`)."""
        return self._per_arm(
            "u_dot_max", n_arm, (self.v_dot_max, self.omega_dot_max, self.qddot_max)
        )

    def _per_arm(self, name: str, n_arm: int, values: tuple[float, float, float]) -> np.ndarray:
        """``[values[0], values[1], values[2] × n_arm]``, cached by (name, n_arm)."""
        key = (name, n_arm)
        cached = self._arrays.get(key)
        if cached is None:
            cached = np.concatenate([values[:2], np.full(n_arm, values[2])])
            cached.setflags(write=False)
            self._arrays[key] = cached
        return cached

    @functools.cached_property
    def _arrays(self) -> dict[tuple[str, int], np.ndarray]:
        """The arrays of :meth:`u_max` and :meth:`u_dot_max` computed so far."""
        return {}

    @functools.cached_property
    def gains(self) -> np.ndarray:
        """Diagonal of K = diag(k_ep·I₃, k_er·I₃) (read-only: computed once, read every tick)."""
        gains = np.array([self.k_ep] * 3 + [self.k_er] * 3)
        gains.setflags(write=False)
        return gains
