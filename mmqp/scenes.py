"""Seeded stress scenes: a base transfer with obstacles aimed at robot parts, labelled avoidable or not.

Every scene is a straight transfer of the held tool (start pose of the shipped scenarios,
target 1–1.8 m ahead, duration 4–6 s, dt = 2 ms) with 1–6 obstacles: the family's own
obstacles, aimed at a robot part at the time the nominal motion brings that part there, and
static or slowly moving clutter at least 1.5 m from the path. Moving obstacles keep their
velocity for the whole run (T and the settling time after it): they pass by rather than stop
beside the robot's target; one lowered onto the deck is lifted off again. A run ends
:data:`SETTLE` after T, or :data:`PASSED_SETTLE` after its last obstacle has left the robot's
corridor if that is later (within :data:`PASS_WAIT`): one along the robot's lane pushes it
back until it has passed, a load over the deck holds the base off its target until lifted.
The nominal motion is the start configuration carried along the end-effector reference (the
base drives straight at its heading, the arm keeps its posture); the scene is built from it,
never from a controller run.

**Avoidability.** An obstacle is *unavoidable* when its closing speed along the contact
normal n̂ (obstacle → robot point P) exceeds the robot's best escape speed there,
``Σ_i |n̂ᵀ J_P,i| u_max,i`` (J_P in u = [v, ω, q̇]: the base cannot move sideways), or when it
starts with too little room to react: less than 1.5 m from every part and closer than
r_sup + c²/(2·a) with a = 1 m/s² braking. A scene is avoidable when all its obstacles are;
"start_inside" scenes never are.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .controller import initial_configuration
from .errors import InvalidInputError, unknown_name
from .geometry.trajectories import quintic
from .params import Params
from .robot import Robot
from .scenario import Obstacle, Scenario

FAMILIES = (
    "crossing_tool",
    "crossing_forearm",
    "crossing_elbow",
    "head_on",
    "overtaking",
    "down_onto_deck",
    "base_front",
    "base_side",
    "two_equidistant",
    "pinch",
    "start_inside",
    "target_blocked",
)

#: Obstacles starting at least this far from every part are avoidable by distance [m].
FAR = 1.5
#: Braking the robot is granted to react to a nearer obstacle [m/s²].
BRAKING = 1.0
_DT = 0.002  # control period [s]
#: Time every scene's run goes on after its reference has ended, holding the target [s]: an
#: obstacle met late in the transfer (up to T − 0.5 s) leaves the tool time to come back, as a
#: real task would. The tool's error decays as exp(−k_ep·t) once the obstacle has passed
#: (k_ep = 1/s by default): a detour of 0.3 m needs ln(30)/k_ep = 3.4 s to come within the 1 cm
#: tolerance, and the obstacle ~1 s to clear, hence five time constants.
SETTLE = 5.0
#: Time every run goes on after its last obstacle has left the robot's corridor [s]
#: (:meth:`_Builder.pass_time`): an obstacle along the robot's lane (base front, head-on)
#: pushes the robot back until it has gone by, up to the whole transfer; from an error of 3 m
#: the tool's error decays within its 1 cm tolerance in ln(300)/k_ep = 5.7 s, once the base
#: has turned back towards it (up to half a turn at its yaw-rate limit, ~2 s) and accelerated.
#: Before this, a run ended at T + SETTLE with the obstacle still in the robot's lane, or
#: parked where the base stands at its target: 37 of 42 base_front scenes (seed 0) missed
#: their target, most of them by 0.4–1.6 m.
PASSED_SETTLE = 10.0
#: Latest time after T [s] up to which a run waits for its obstacles to pass (an obstacle
#: still in the corridor then is left where it is: the robot must go around it, as around a
#: static one).
PASS_WAIT = 20.0
#: Speed [m/s] below which an obstacle is not waited for: waiting does not clear it.
PASS_SPEED = 0.02
_PASS_STEP = 0.05  # sampling of the obstacles' motion when looking for their pass [s]
_CORRIDOR_STAGES = 9  # nominal configurations sampled along the transfer
_PART_LABELS = {
    "cp_tool": "tool",
    "cp_elbow": "elbow",
    "cp_wrist1": "wrist",
    "base_center": "base",
}
_START = np.array([0.5, 0.0, 1.1, np.pi, np.pi, 0.0])  # the shipped scenarios' tool pose


@dataclass(frozen=True)
class Scene:
    """A generated scenario and its labels.

    Attributes:
        scenario: The scenario (name ``<family>-<index:04d>``).
        family: One of :data:`FAMILIES`.
        avoidable: Whether escape is physically possible for every obstacle (module docstring).
        target_blocked: Whether an obstacle ends the run within r_sup of the target or of the
            nominal robot at the target (its base included).
        why: The labels' reasons with figures (closing and escape speeds in [m/s]).
    """

    scenario: Scenario
    family: str
    avoidable: bool
    target_blocked: bool
    why: str


class _Nominal:
    """The nominal motion of a transfer: q(t) and the robot's parts along it."""

    def __init__(self, robot: Robot, scenario: Scenario) -> None:
        self.robot, self.scenario = robot, scenario
        self.q0 = initial_configuration(robot, scenario)
        self.shift = scenario.ee_target[:3] - scenario.ee_start[:3]
        names = [robot.model.site(i).name for i in range(robot.model.nsite)]
        self.site = {name: i for i, name in enumerate(names)}

    def q(self, t: float) -> np.ndarray:
        q = self.q0.copy()
        q[:2] += quintic(t, self.scenario.duration)[0] * self.shift[:2]
        return q

    def sites(self, t: float) -> np.ndarray:
        return self.robot.site_positions(self.q(t))

    def distance(self, t: float, p: np.ndarray) -> float:
        """Distance in [m] of point p to the arm's segments and the base prism at t."""
        return float(self.distances(t, p[None, :])[0])

    def distances(self, t: float, points: np.ndarray) -> np.ndarray:
        """(m,) distances in [m] of points (m, 3) to the arm's segments and the base prism at t."""
        q = self.q(t)
        sites = self.robot.site_positions(q)
        ends = sites[self.robot.segment_sites]  # (n_seg, 2, 3)
        a, ab = ends[None, :, 0], ends[None, :, 1] - ends[None, :, 0]  # (1, n_seg, 3)
        rel = points[:, None, :] - a
        s = np.clip(np.sum(rel * ab, 2) / np.maximum(np.sum(ab**2, 2), 1e-12), 0.0, 1.0)
        arm = np.min(np.linalg.norm(rel - s[..., None] * ab, axis=2), axis=1)
        c, si = np.cos(q[2]), np.sin(q[2])
        dx, dy = points[:, 0] - q[0], points[:, 1] - q[1]
        local = np.stack([c * dx + si * dy, -si * dx + c * dy], axis=1)
        geo = self.robot.base
        out_xy = np.maximum(np.abs(local) - [geo.length / 2, geo.width / 2], 0.0)
        out_z = np.maximum(np.maximum(points[:, 2] - geo.height, -points[:, 2]), 0.0)
        return np.minimum(arm, np.hypot(np.linalg.norm(out_xy, axis=1), out_z))

    def escape_speed(self, t: float, body_id: int, p: np.ndarray, normal: np.ndarray) -> float:
        """Best escape speed in [m/s] of point p on body_id along the unit normal at t."""
        jac = self.robot.jacobian_u(self.q(t), body_id, p)
        u_max = self.scenario.params.u_max(self.robot.n_arm)
        return float(np.sum(np.abs(normal @ jac) * u_max))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _moving(p_meet: np.ndarray, velocity: np.ndarray, t_meet: float, T: float) -> Obstacle:
    """An obstacle passing p_meet at t_meet with a constant velocity over [0, T] (the run)."""
    points = np.array([p_meet - velocity * t_meet, p_meet + velocity * (T - t_meet)])
    return Obstacle(points, np.array([0.0, T]))


class _Builder:
    """One scene of a family: the transfer, the aimed obstacles, the clutter, the labels."""

    def __init__(self, robot: Robot, family: str, index: int, rng: np.random.Generator) -> None:
        self.robot, self.family, self.rng = robot, family, rng
        length = rng.uniform(1.0, 1.8)  # [m]
        target = _START.copy()
        target[:3] += [length, rng.uniform(-0.3, 0.3), rng.uniform(-0.25, 0.2)]
        duration = float(np.clip(round(3.2 * length, 1), 4.0, 6.0))
        self.params = Params(k_ep=1.0, k_er=2.0)
        self.base = Scenario(
            name=f"{family}-{index:04d}",
            description=f"stress scene: {family.replace('_', ' ')}",
            duration=duration,
            settle=SETTLE,
            dt=_DT,
            ee_start=_START.copy(),
            ee_target=target,
            base_start=np.zeros(3),
            params=self.params,
        )
        self.nominal = _Nominal(robot, self.base)
        self.obstacles: list[Obstacle] = []
        #: End of the run [s]: moving obstacles keep their velocity until then (they pass by;
        #: one that stopped at T beside the robot's target would block it, unlabelled).
        self.end = duration + SETTLE
        #: (part, t_meet [s], aimed point [m]) of each obstacle; part "" for clutter.
        self.aims: list[tuple[str, float, np.ndarray]] = []

    # ------------------------------------------------------------------ aiming
    def part(self, name: str, t: float) -> np.ndarray:
        sites = self.nominal.sites(t)
        if name == "forearm":
            return 0.5 * (
                sites[self.nominal.site["cp_elbow_offset"]] + sites[self.nominal.site["cp_wrist1"]]
            )
        return sites[self.nominal.site[name]].copy()

    def meet_time(self, speed: float) -> float:
        T = self.base.duration
        return float(
            np.clip(max(self.rng.uniform(1.2, T - 1.0), FAR / max(speed, 1e-9)), 0.5, T - 0.5)
        )

    def aim(self, part: str, direction: np.ndarray, speed: float, offset: float = 0.0) -> None:
        """An obstacle at `speed` [m/s] along `direction`, meeting the part (± offset [m])."""
        t_meet = self.meet_time(speed)
        p = self.part(part, t_meet) + offset * _unit(np.cross(direction, [0.0, 0.0, 1.0]) + 1e-9)
        self.add(_moving(p, speed * _unit(direction), t_meet, self.end), part, t_meet, p)

    def add(self, obstacle: Obstacle, part: str, t_meet: float, p_aim: np.ndarray) -> None:
        z = np.clip(obstacle.waypoints[:, 2], 0.05, 1.8)
        waypoints = obstacle.waypoints.copy()
        waypoints[:, 2] = z
        label = _PART_LABELS.get(part, part)
        self.obstacles.append(Obstacle(waypoints, obstacle.times, f"at {label}"))
        self.aims.append((part, t_meet, p_aim))

    def speed(self, low: float = 0.0, high: float = 1.0) -> float:
        return float(self.rng.uniform(low, high))

    def side(self) -> float:
        return float(self.rng.choice([-1.0, 1.0]))

    def clutter(self, count: int) -> None:
        """Static or slow obstacles ≥ 1.6 m beside the transfer line, moving along it."""
        start, shift = _START[:3], self.base.ee_target[:3] - _START[:3]
        for _ in range(count):
            along = start + self.rng.uniform(-0.5, 1.3) * shift
            p = along + np.array([0.0, self.side() * self.rng.uniform(1.6, 3.0), 0.0])
            p[2] = self.rng.uniform(0.05, 1.8)
            v = self.speed(0.0, 0.5) * np.array([self.side(), 0.0, 0.0])
            o = _moving(p, v, 0.0, self.end)
            self.obstacles.append(Obstacle(o.waypoints, o.times, "clutter"))
            self.aims.append(("", 0.0, p))

    # ------------------------------------------------------------------ labels
    def label(
        self, obstacle: Obstacle, part: str, t_meet: float, p: np.ndarray
    ) -> tuple[bool, str]:
        r_sup, T = self.params.r_sup, self.base.duration
        d0 = self.nominal.distance(0.0, obstacle.position(0.0))
        if self.family == "start_inside" and part:
            return False, f"starts {d0:.3f} m from the robot, inside r_min"
        if not part:  # clutter
            return True, f"clutter {d0:.2f} m away"
        velocity = obstacle.velocity(min(t_meet, T - 1e-6))
        closing = float(np.linalg.norm(velocity))
        if self.family == "down_onto_deck":
            return self.deck_label(obstacle, t_meet, p, d0)
        normal = _unit(velocity) if closing > 0 else _unit(p - obstacle.position(t_meet) + 1e-9)
        site = self.nominal.site["cp_wrist1" if part == "forearm" else part]
        body = int(self.robot.model.site_bodyid[site])
        escape = self.nominal.escape_speed(t_meet, body, p, normal)
        room = d0 >= FAR or d0 - r_sup >= closing**2 / (2 * BRAKING)
        ok = closing < escape and room
        return ok, f"{part}: closing {closing:.2f} m/s, escape {escape:.2f} m/s, starts {d0:.2f} m"

    def deck_label(
        self, obstacle: Obstacle, t_meet: float, p: np.ndarray, d0: float
    ) -> tuple[bool, str]:
        """From above, the base escapes only along its heading: it must drive out from under
        the obstacle, (L/2 − |x|) + r_sup, before the obstacle is r_sup above the deck."""
        geo, r_sup = self.robot.base, self.params.r_sup
        x_local = p[0] - self.nominal.q(t_meet)[0]
        need = geo.length / 2 - abs(x_local) + r_sup  # [m]
        heights = obstacle.waypoints[:, 2] - geo.height
        descent = float(heights[0] - heights[1])
        if descent <= 0 or heights[0] <= r_sup:
            return False, f"deck: starts {heights[0]:.2f} m above the deck"
        t_free = (heights[0] - r_sup) / descent * (obstacle.times[1] - obstacle.times[0])
        v = self.params.v_max
        t_need = need / v + v / (2 * BRAKING)
        ok = t_need < t_free and d0 > r_sup
        return ok, f"deck: drive out {need:.2f} m in {t_need:.1f} s, {t_free:.1f} s available"

    # ------------------------------------------------------------------ the run's end
    def pass_time(self, obstacle: Obstacle) -> float:
        """Time [s] after which the obstacle (moving on at its last velocity if its motion
        lasts the run) stays r_sup clear of the robot's corridor: the nominal robot at
        :data:`_CORRIDOR_STAGES` stages of the transfer, the target's included. 0 for one never
        in it, or in it for good and slower than :data:`PASS_SPEED` then (waiting does not
        clear it); T + :data:`PASS_WAIT` for one still moving in it then."""
        T = self.base.duration
        times = np.arange(0.0, T + PASS_WAIT + _PASS_STEP / 2, _PASS_STEP)
        moving_on = self.extended(obstacle, float(times[-1]))
        # Piecewise linear, held at the ends: Obstacle.position at every sample, in one go.
        points = np.stack(
            [np.interp(times, moving_on.times, moving_on.waypoints[:, k]) for k in range(3)], 1
        )
        near = np.zeros(len(times), dtype=bool)
        for stage in np.linspace(0.0, T, _CORRIDOR_STAGES):
            near |= self.nominal.distances(float(stage), points) < self.params.r_sup
        inside = np.flatnonzero(near)
        if not len(inside):
            return 0.0
        if inside[-1] < len(times) - 1:
            return float(times[inside[-1]])
        speed = np.linalg.norm(moving_on.velocity(float(times[-1]) - 1e-9))
        return T + PASS_WAIT if speed >= PASS_SPEED else 0.0

    def extended(self, obstacle: Obstacle, end: float) -> Obstacle:
        """The obstacle moving on at its last velocity from the old end of the run to ``end``
        [s], as it was before then; one that reaches the height bounds (0.05–1.8 m) goes on
        horizontally from there."""
        last = obstacle.times[-1]
        if end <= self.end or last < self.end or len(obstacle.times) < 2:
            return obstacle
        p, velocity = obstacle.waypoints[-1], obstacle.velocity(last - 1e-9)
        points, times = [obstacle.waypoints], [obstacle.times]
        if velocity[2] != 0.0:
            bound = 0.05 if velocity[2] < 0.0 else 1.8
            t_bound = last + (bound - p[2]) / velocity[2]
            if last < t_bound < end:
                p = p + (t_bound - last) * velocity
                points.append(p[None, :])
                times.append(np.array([t_bound]))
                last, velocity = t_bound, velocity * [1.0, 1.0, 0.0]
        points.append((p + (end - last) * velocity)[None, :])
        times.append(np.array([end]))
        return Obstacle(np.vstack(points), np.concatenate(times), obstacle.name)

    def scene(self) -> Scene:
        T = self.base.duration
        passed = max((self.pass_time(o) for o in self.obstacles), default=0.0)
        end = max(self.end, passed + PASSED_SETTLE)
        self.obstacles = [self.extended(o, end) for o in self.obstacles]
        self.end = end
        scenario = dataclasses.replace(
            self.base, settle=round(end - T, 2), obstacles=tuple(self.obstacles)
        )
        labels = [self.label(o, *aim) for o, aim in zip(self.obstacles, self.aims, strict=True)]
        target = scenario.ee_target[:3]
        # Blocked: an obstacle that ends the run at the tool's target, or in the way of the
        # robot there (within r_sup of the nominal robot at the target, its base included).
        blocked = any(
            np.linalg.norm(o.position(end) - target) < self.params.r_sup
            or self.nominal.distance(T, o.position(end)) < self.params.r_sup
            for o in self.obstacles
        )
        avoidable = all(ok for ok, _ in labels)
        return Scene(
            scenario, self.family, avoidable, bool(blocked), "; ".join(w for _, w in labels)
        )


# ---------------------------------------------------------------------- families
_LEFT = np.array([0.0, 1.0, 0.0])
_AHEAD = np.array([1.0, 0.0, 0.0])
_DOWN = np.array([0.0, 0.0, -1.0])


def _crossing(b: _Builder) -> None:
    part = {"crossing_tool": "cp_tool", "crossing_forearm": "forearm", "crossing_elbow": "cp_elbow"}
    direction = b.side() * _LEFT + b.rng.uniform(-0.3, 0.3) * _AHEAD
    b.aim(part[b.family], direction, b.speed(0.1), b.rng.uniform(-0.05, 0.05))


def _head_on(b: _Builder) -> None:
    b.aim(str(b.rng.choice(["cp_tool", "forearm", "cp_wrist1"])), -_AHEAD, b.speed(0.1))


def _overtaking(b: _Builder) -> None:
    b.aim(str(b.rng.choice(["cp_tool", "forearm", "cp_elbow"])), _AHEAD, b.speed(0.6, 1.0))


def _down_onto_deck(b: _Builder) -> None:
    rng, t_meet = b.rng, b.meet_time(0.5)
    p = b.nominal.q(t_meet)[:3].copy()
    p[0] += rng.uniform(-0.3, 0.3)
    p[1] += rng.uniform(-0.2, 0.2)
    p[2] = b.robot.base.height + rng.uniform(0.02, 0.1)
    start = p - b.speed(0.1, 0.6) * _DOWN * t_meet
    # A load lowered towards the deck and lifted off again as fast (had it stayed, it would
    # sit where the base is at t_meet, in the way of the base's own target, unlabelled).
    times = np.array([0.0, t_meet, 2.0 * t_meet])
    b.add(Obstacle(np.array([start, p, start]), times), "base_center", t_meet, p)


def _base(b: _Builder) -> None:
    rng, speed = b.rng, b.speed(0.0)
    t_meet = b.meet_time(speed)
    q, geo = b.nominal.q(t_meet), b.robot.base
    if b.family == "base_front":
        p = q[:3] + np.array([geo.length / 2 + 0.35, rng.uniform(-0.2, 0.2), 0.0])
        direction = -_AHEAD
    else:
        sign = b.side()
        p = q[:3] + np.array([rng.uniform(-0.3, 0.3), sign * geo.width / 2, 0.0])
        direction = -sign * _LEFT
    p[2] = rng.uniform(0.05, geo.height)
    b.add(_moving(p, speed * direction, t_meet, b.end), "base_center", t_meet, p)


def _two_equidistant(b: _Builder) -> None:
    rng, part = b.rng, str(b.rng.choice(["cp_tool", "forearm"]))
    slow, fast = b.speed(0.1, 0.5), b.speed(0.5, 1.0)
    t_meet = b.meet_time(slow)
    p = b.part(part, t_meet)
    gap = rng.uniform(0.15, 0.3)  # both this far from the part at t_meet [m]
    for angle, speed in ((rng.uniform(0.3, 1.2), slow), (-rng.uniform(0.3, 1.2), fast)):
        u = np.array([np.cos(angle), np.sin(angle), rng.uniform(-0.2, 0.2)])
        start = p + (gap + rng.uniform(-0.01, 0.01)) * _unit(u)
        b.add(_moving(start, -speed * _unit(u), t_meet, b.end), part, t_meet, p)


def _pinch(b: _Builder) -> None:
    rng, part = b.rng, str(b.rng.choice(["cp_tool", "forearm", "cp_elbow"]))
    speed = b.speed(0.2, 0.8)
    axis = _unit(np.array([rng.uniform(-0.3, 0.3), 1.0, rng.uniform(-0.2, 0.2)]))
    t_meet = b.meet_time(speed)
    p = b.part(part, t_meet)
    for sign in (1.0, -1.0):
        start = p + sign * 0.12 * axis
        b.add(_moving(start, -sign * speed * axis, t_meet, b.end), part, t_meet, p)


def _start_inside(b: _Builder) -> None:
    rng, part = b.rng, str(b.rng.choice(["cp_tool", "cp_wrist1", "cp_elbow", "forearm"]))
    p = b.part(part, 0.0) + _unit(rng.normal(size=3)) * rng.uniform(0.0, 0.08)
    speed = b.speed(0.0, 0.3)
    b.add(_moving(p, speed * _unit(rng.normal(size=3)), 0.0, b.end), part, 0.0, p)


def _target_blocked(b: _Builder) -> None:
    p = b.base.ee_target[:3] + _unit(b.rng.normal(size=3)) * b.rng.uniform(0.0, 0.05)
    b.add(Obstacle(p[None, :], np.array([0.0])), "cp_tool", b.base.duration, p)


#: Each family's obstacles, added to a builder (the clutter comes after).
_FAMILY_OBSTACLES = {
    "crossing_tool": _crossing,
    "crossing_forearm": _crossing,
    "crossing_elbow": _crossing,
    "head_on": _head_on,
    "overtaking": _overtaking,
    "down_onto_deck": _down_onto_deck,
    "base_front": _base,
    "base_side": _base,
    "two_equidistant": _two_equidistant,
    "pinch": _pinch,
    "start_inside": _start_inside,
    "target_blocked": _target_blocked,
}


def generate(family: str, count: int, seed: int, robot: Robot | None = None) -> list[Scene]:
    """``count`` scenes of one family, the same for the same seed.

    Args:
        family: One of :data:`FAMILIES`.
        count: Number of scenes (≥ 0).
        seed: Seed of the generator; scene i of a family depends on (seed, family, i) only.
        robot: The robot; the paper's MiR100 + UR10 if omitted.

    Raises:
        UnknownNameError: for a family not in :data:`FAMILIES`.
        InvalidInputError: for a negative count.
    """
    if family not in FAMILIES:
        raise unknown_name("scene family", family, FAMILIES)
    if isinstance(count, bool) or not isinstance(count, int) or count < 0:
        raise InvalidInputError(f"count must be an integer >= 0, got {count!r}")
    robot = robot or Robot.mir100_ur10()
    scenes = []
    for i in range(count):
        rng = np.random.default_rng([seed, FAMILIES.index(family), i])
        builder = _Builder(robot, family, i, rng)
        _FAMILY_OBSTACLES[family](builder)
        main = len(builder.obstacles)
        builder.clutter(int(rng.integers(0, min(3, 6 - main) + 1)))
        scenes.append(builder.scene())
    return scenes


def generate_suite(count_per_family: int, seed: int, robot: Robot | None = None) -> list[Scene]:
    """:func:`generate` for every family in :data:`FAMILIES`, in that order."""
    robot = robot or Robot.mir100_ur10()
    return [s for f in FAMILIES for s in generate(f, count_per_family, seed, robot)]


def _numbers(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{float(v):.4f}" for v in values) + "]"


def to_toml(scene: Scene) -> str:
    """The scene as a scenario TOML file (loadable by :func:`mmqp.load_scenario`)."""
    s = scene.scenario
    label = "avoidable" if scene.avoidable else "unavoidable"
    lines = [
        f'description = "{s.description} ({s.name}, {label}; generated by mmqp.scenes)"',
        f"# labels: {scene.why}",
        f"duration = {s.duration}  # T [s]",
        f"settle = {s.settle}  # the run goes on after T, holding the target [s]",
        f"dt = {s.dt}  # control period [s]",
        "",
        "[start]",
        f"position = {_numbers(s.ee_start[:3])}  # [m]",
        f"zyz_deg = {_numbers(np.degrees(s.ee_start[3:]))}",
        "",
        "[target]",
        f"position = {_numbers(s.ee_target[:3])}  # [m]",
        f"zyz_deg = {_numbers(np.degrees(s.ee_target[3:]))}",
        f"tolerance = {s.goal_tolerance}  # [m]",
        "",
        "[controller]",
        f"k_ep = {s.params.k_ep}  # [1/s]",
        f"k_er = {s.params.k_er}  # [1/s]",
    ]
    for o in s.obstacles:
        points = ", ".join(_numbers(p) for p in o.waypoints)
        lines += [
            "",
            "[[obstacles]]",
            f'name = "{o.name}"',
            f"waypoints = [{points}]  # [m]",
            f"times = {_numbers(o.times)}  # [s]",
        ]
    return "\n".join(lines) + "\n"
