"""Scenarios: TOML files describing the start, the target, the obstacles and the parameters of a run."""

from __future__ import annotations

import bisect
import dataclasses
import functools
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .environment.clouds import CLOUD_SHAPES, CloudSource
from .errors import InvalidInputError, ScenarioError, unknown_name
from .params import Params

#: Damper speed ξ in [m/s] of the QP mode's obstacle dampers (``ObstacleDamperLimit``'s default).
DAMPER_SPEED = 0.5
#: Default largest number of control ticks a run may take (``mmqp run --max-ticks``).
MAX_TICKS = 10**7
#: Valid range of every weight (``w_mp``, ``w_a`` and the zone-2 weights): the paper's weights
#: span 1e-5 … 1e5; far outside, the weighted problem is numerically meaningless.
WEIGHT_RANGE = (1e-6, 1e6)

_TOP_KEYS = {
    "description",
    "duration",
    "settle",
    "dt",
    "start",
    "target",
    "controller",
    "zones",
    "obstacles",
    "environment",
    "clouds",
}
_POSE_KEYS = {"position", "zyz_deg"}
_TARGET_KEYS = _POSE_KEYS | {"tolerance"}
_START_KEYS = _POSE_KEYS | {"base_position", "base_yaw_deg", "arm_q"}
_ZONE_KEYS = {"enabled", "zone1_distance", "zone2_distance", "w_mp", "w_a", "blend"}
_OBSTACLE_KEYS = {"start", "end", "waypoints", "times", "name", "radius"}
_ENVIRONMENT_KEYS = {"mjcf", "voxel", "bodies"}
_BODY_KEYS = {"body", "start", "end", "waypoints", "times"}
_CLOUD_KEYS = {"start", "end", "waypoints", "times", "name", "shape", "points"}
_CONTROLLER_KEYS = {f.name for f in dataclasses.fields(Params) if not f.name.startswith("zone")} - {
    "zones"
}


@dataclass(frozen=True)
class Obstacle:
    """A spherical obstacle moving piecewise-linearly through waypoints.

    Attributes:
        waypoints: (k, 3) positions in [m].
        times: (k,) increasing times in [s] at which the waypoints are reached.
        name: Label for logs and plots.
        radius: The sphere's radius in [m] (0: a point); distances are to its surface.
    """

    waypoints: np.ndarray
    times: np.ndarray
    name: str = ""
    radius: float = 0.0

    @functools.cached_property
    def _table(self) -> tuple[list[float], list[list[float]]]:
        """The times and waypoints as plain floats (a tick reads a handful of them)."""
        return self.times.tolist(), self.waypoints.tolist()

    def state(self, t: float) -> tuple[list[float], list[float]]:
        """Position [m] and velocity [m/s] at time t [s], as plain floats: the position held
        at the ends, the velocity zero outside the waypoint times."""
        times, points = self._table
        k = bisect.bisect_right(times, t) - 1
        if k < 0 or k >= len(times) - 1:
            return list(points[0 if k < 0 else -1]), [0.0, 0.0, 0.0]
        a, b = points[k], points[k + 1]
        span = times[k + 1] - times[k]
        f = (t - times[k]) / span
        return (
            [a[i] + f * (b[i] - a[i]) for i in range(3)],
            [(b[i] - a[i]) / span for i in range(3)],
        )

    def states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, 3) positions [m] and (m, 3) velocities [m/s] at the times t (m,) [s]:
        :meth:`state` at each, bit for bit (the same operations, on arrays)."""
        times, points = self.times, self.waypoints
        last = len(times) - 1
        k = np.searchsorted(times, t, side="right") - 1
        position = points[np.where(k < 0, 0, last)]  # held at the ends
        velocity = np.zeros((len(t), 3))
        inside = (k >= 0) & (k < last)
        if inside.any():
            j = k[inside]
            a, b = points[j], points[j + 1]
            span = (times[j + 1] - times[j])[:, None]
            f = (t[inside, None] - times[j, None]) / span
            position[inside] = a + f * (b - a)
            velocity[inside] = (b - a) / span
        return position, velocity

    def position(self, t: float) -> np.ndarray:
        """(3,) position in [m] at time t [s] (held at the ends)."""
        return np.array(self.state(t)[0])

    def velocity(self, t: float) -> np.ndarray:
        """(3,) velocity in [m/s] at time t [s] (zero outside the waypoint times)."""
        return np.array(self.state(t)[1])


@dataclass(frozen=True)
class Scenario:
    """One run: references, obstacles and parameters.

    Attributes:
        name: Scenario name (file stem).
        description: One line.
        duration: T, duration of the reference motion in [s]; the run lasts T.
        dt: Control period in [s].
        ee_start: (6,) start pose [x, y, z, α, β, γ] in [m, rad] (ZYZ).
        ee_target: (6,) target pose in [m, rad].
        base_start: (3,) base pose [x, y, θ] in [m, rad].
        params: Controller parameters.
        obstacles: The obstacles.
        arm_q: (n_arm,) start arm joint angles in [rad] (``[start] arm_q``), or None: the arm
            then starts where the inverse kinematics puts the start pose.
        goal_tolerance: Final end-effector position error in [m] under which the target
            counts as reached (``[target] tolerance``; default 1 cm).
        settle: Time the run goes on after the reference has ended, holding the target, in [s]
            (``settle``; default 0: the run ends with the reference, as the paper's).
        environment: The scene MJCF file (``[environment] mjcf``, relative to the TOML file),
            or None.
        voxel: Edge of the cubes the point clouds are downsampled to in [m]
            (``[environment] voxel``), or None.
        clouds: Point-cloud sources given to the controller every tick (``[[clouds]]``).
        scene_bodies: The scene's mocap bodies that move (``[[environment.bodies]]``), each an
            :class:`Obstacle` timing law named by its body, moving the body's position.
    """

    name: str
    description: str
    duration: float
    dt: float
    ee_start: np.ndarray
    ee_target: np.ndarray
    base_start: np.ndarray
    params: Params
    obstacles: tuple[Obstacle, ...] = field(default_factory=tuple)
    settle: float = 0.0
    goal_tolerance: float = 0.01
    arm_q: np.ndarray | None = None
    environment: Path | None = None
    voxel: float | None = None
    clouds: tuple[CloudSource, ...] = field(default_factory=tuple)
    scene_bodies: tuple[Obstacle, ...] = field(default_factory=tuple)

    @property
    def obstacle_radius(self) -> np.ndarray | None:
        """(n,) the obstacles' radii in [m], or None if all are points."""
        radius = np.array([o.radius for o in self.obstacles])
        return radius if np.any(radius > 0.0) else None

    @property
    def has_surroundings(self) -> bool:
        """Whether a scene or a point cloud joins the obstacles."""
        return self.environment is not None or bool(self.clouds)

    def cloud_state(self, t: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(p, 3) every cloud's points [m] and (p, 3) their velocities [m/s] at t [s], or
        (None, None) without clouds."""
        if not self.clouds:
            return None, None
        points = [c.points(t) for c in self.clouds]
        velocity = [np.tile(c.velocity(t), (c.n_points, 1)) for c in self.clouds]
        if len(self.clouds) == 1:  # as they are: no copy
            return points[0], velocity[0]
        return np.vstack(points), np.vstack(velocity)

    @property
    def ticks(self) -> int:
        """Number of control ticks of a run: round((T + settle)/dt) + 1 (t = 0 … T + settle)."""
        return round((self.duration + self.settle) / self.dt) + 1

    def obstacle_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) positions [m] and (n, 3) velocities [m/s] of the obstacles at t [s]."""
        if not self.obstacles:
            return np.zeros((0, 3)), np.zeros((0, 3))
        states = [o.state(t) for o in self.obstacles]
        return np.array([p for p, _ in states]), np.array([v for _, v in states])

    def obstacle_states(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, n, 3) positions [m] and (m, n, 3) velocities [m/s] of the obstacles at the
        times t (m,) [s]: :meth:`obstacle_state` at each, bit for bit, in a few array
        operations (the simulator's loop takes them a block of ticks at a time)."""
        if not self.obstacles:
            return np.zeros((len(t), 0, 3)), np.zeros((len(t), 0, 3))
        states = [o.states(t) for o in self.obstacles]
        return np.stack([p for p, _ in states], axis=1), np.stack([v for _, v in states], axis=1)

    def with_dt(self, dt: float) -> Scenario:
        """The same scenario with another control period in [s]."""
        if not np.isfinite(dt) or dt <= 0 or dt > self.duration:
            raise ScenarioError(f"dt must be in (0, duration = {self.duration}] s, got {dt!r}")
        check_dt(float(dt), self.params)
        return dataclasses.replace(self, dt=float(dt))


def dt_bound(params: Params) -> float:
    """Largest sound control period in [s]: r_inf/(3·ξ).

    A damper lets a part approach r_min by at most ξ·dt·(d − r_min)/(r − r_min) per tick, so
    no part crosses r_min while ξ·dt < r − r_min; with r = 4/3·r_min and r_min ≥ r_inf the
    smallest r − r_min is r_inf/3 (docs/theory.md: 66 ms for the default radii).
    """
    return params.r_inf / 3.0 / DAMPER_SPEED


def check_dt(dt: float, params: Params) -> float:
    """``dt`` in [s] if below :func:`dt_bound`, else a ScenarioError naming both."""
    bound = dt_bound(params)
    if not dt < bound:
        raise ScenarioError(
            f"dt = {dt:g} s is too long: it must be < r_inf/(3·ξ) = {bound * 1e3:.1f} ms "
            f"(r_inf = {params.r_inf} m, damper speed ξ = {DAMPER_SPEED} m/s) for the dampers "
            "to keep every part out of r_min"
        )
    return dt


def check_ticks(scenario: Scenario, max_ticks: int = MAX_TICKS) -> int:
    """The scenario's tick count if at most ``max_ticks``, else an InvalidInputError.

    A run keeps a log entry per tick, so the tick count bounds its time and memory.
    """
    if scenario.ticks > max_ticks:
        raise InvalidInputError(
            f"{scenario.name}: duration = {scenario.duration:g} s at dt = {scenario.dt:g} s is "
            f"{scenario.ticks} ticks, more than the limit of {max_ticks}; use a longer dt, a "
            "shorter duration, or raise --max-ticks"
        )
    return scenario.ticks


def check_params(params: Params) -> Params:
    """Refuse parameter values outside their documented ranges (docs/scenarios.md).

    Params itself checks positivity and the orderings; this adds what the controller needs
    to be meaningful: weights within :data:`WEIGHT_RANGE` and, for the pointed footprint,
    α_mp in (atan(D/L), 90°) of the robot's base (Eq. 10), checked here rather than when the
    first obstacle comes near.
    """
    from .geometry.footprint import BaseGeometry

    low, high = WEIGHT_RANGE
    for name in ("w_mp", "w_a", "zone2_w_mp", "zone2_w_a"):
        value = getattr(params, name)
        if not low <= value <= high:
            raise ScenarioError(f"{name} = {value!r} must lie in [{low:g}, {high:g}]")
    if params.pointed:
        base = BaseGeometry()
        low_deg = float(np.degrees(base.alpha_min))
        if not low_deg < params.alpha_mp_deg < 90.0:
            raise ScenarioError(
                f"alpha_mp_deg = {params.alpha_mp_deg!r} must lie in (atan(D/L) = {low_deg:.2f}, "
                f"90) deg for the pointed footprint (Eq. 10; D = {base.width} m, L = "
                f"{base.length} m), or set pointed = false"
            )
    return params


def check_arm_q(arm_q: np.ndarray) -> np.ndarray:
    """(n_arm,) start arm angles in [rad] within the paper robot's joint ranges, else an error."""
    from .robot import Robot

    robot = Robot.mir100_ur10()
    if arm_q.shape != (robot.n_arm,):
        raise ScenarioError(
            f"start.arm_q must be a list of {robot.n_arm} joint angles in rad, got "
            f"{len(arm_q)} values"
        )
    low, high = robot.joint_range[:, 0], robot.joint_range[:, 1]
    outside = [
        f"{name} = {value:g} rad not in [{lo:g}, {hi:g}]"
        for name, value, lo, hi in zip(robot.arm_joints, arm_q, low, high, strict=True)
        if not lo <= value <= hi
    ]
    if outside:
        raise ScenarioError(f"start.arm_q outside the joint ranges: {'; '.join(outside)}")
    return arm_q


def scenario_dir() -> Path:
    """Folder of the shipped scenarios (inside the wheel, or the repository's scenarios/)."""
    packaged = Path(str(resources.files("mmqp"))) / "scenarios"
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parent.parent / "scenarios"


def list_scenarios() -> dict[str, str]:
    """Shipped scenario names and their one-line descriptions."""
    out = {}
    for path in sorted(scenario_dir().glob("*.toml")):
        with path.open("rb") as fh:
            out[path.stem] = str(tomllib.load(fh).get("description", ""))
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name, or a TOML file by path.

    Raises:
        UnknownNameError: for a name that is neither a shipped scenario nor a file.
        ScenarioError: for a missing or unreadable file, or a malformed one (the message
            names the file once, then the key and what was expected).
    """
    path = Path(name_or_path)
    if not path.is_file():
        candidate = scenario_dir() / f"{name_or_path}.toml"
        if candidate.is_file():
            path = candidate
        elif path.suffix or len(path.parts) > 1:  # meant as a path, not a shipped name
            what = "not a file" if path.exists() else "file not found"
            raise ScenarioError(f"{what}: {path}")
        else:
            raise unknown_name("scenario", str(name_or_path), list_scenarios())
    try:
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
        return _parse(raw, path.stem, path.resolve().parent)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{path}: not UTF-8 text (byte {exc.start}: {exc.object[exc.start : exc.start + 1]!r})"
            "; TOML files must be UTF-8"
        ) from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read: {exc.strerror}") from None
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


# ------------------------------------------------------------------------ parsing
def _check_keys(table: dict[str, Any], allowed: set[str], where: str) -> None:
    extra = set(table) - allowed
    if extra:
        raise ScenarioError(
            f"unknown key(s) {sorted(extra)} in {where}; allowed keys: {sorted(allowed)}"
        )


def _number(value: Any, key: str, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise ScenarioError(f"{key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ScenarioError(f"{key} must be > 0, got {value!r}")
    return float(value)


def _vector(value: Any, size: int, key: str) -> np.ndarray:
    if not isinstance(value, list) or len(value) != size:
        raise ScenarioError(f"{key} must be a list of {size} numbers, got {value!r}")
    return np.array([_number(v, key) for v in value])


def _pose(table: Any, key: str, allowed: set[str]) -> np.ndarray:
    if not isinstance(table, dict) or "position" not in table:
        raise ScenarioError(f"[{key}] must be a table with position = [x, y, z] (m)")
    _check_keys(table, allowed, f"[{key}]")
    position = _vector(table["position"], 3, f"{key}.position")
    zyz = _vector(table.get("zyz_deg", [180.0, 180.0, 0.0]), 3, f"{key}.zyz_deg")
    return np.concatenate([position, np.radians(zyz)])


def _obstacle(table: Any, index: int, duration: float) -> Obstacle:
    where = f"obstacles[{index}]"
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table")
    _check_keys(table, _OBSTACLE_KEYS, where)
    name = table.get("name", f"obstacle {index + 1}")
    if not isinstance(name, str):
        raise ScenarioError(f"{where}.name must be a string, got {name!r}")
    radius = _number(table.get("radius", 0.0), f"{where}.radius")
    if radius < 0.0:
        raise ScenarioError(f"{where}.radius = {radius} m must be >= 0 (0: a point)")
    waypoints, times = _timing(table, where, duration)
    return Obstacle(waypoints, times, name, radius)


def _timing(table: dict[str, Any], where: str, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """The waypoints (k, 3) [m] and times (k,) [s] of a start/end or waypoints/times table."""
    if "waypoints" in table:
        if "start" in table or "end" in table:
            raise ScenarioError(f"{where}: give either start/end or waypoints/times, not both")
        points = table["waypoints"]
        if not isinstance(points, list) or not points:
            raise ScenarioError(f"{where}.waypoints must be a non-empty list of [x, y, z]")
        waypoints = np.array([_vector(p, 3, f"{where}.waypoints") for p in points])
        if "times" not in table:
            raise ScenarioError(f"{where}.times is required with waypoints (s)")
        times = _vector(table["times"], len(points), f"{where}.times")
        if np.any(np.diff(times) <= 0):
            raise ScenarioError(f"{where}.times must increase strictly, got {times.tolist()}")
        return waypoints, times
    if "start" not in table:
        raise ScenarioError(f"{where} needs start = [x, y, z] (m) or waypoints")
    if "times" in table:
        raise ScenarioError(
            f"{where}.times is only allowed with waypoints; a start/end obstacle moves "
            "over the whole duration"
        )
    start = _vector(table["start"], 3, f"{where}.start")
    end = _vector(table.get("end", table["start"]), 3, f"{where}.end")
    return np.array([start, end]), np.array([0.0, duration])


def _cloud(table: Any, index: int, duration: float) -> CloudSource:
    where = f"clouds[{index}]"
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table")
    _check_keys(table, _CLOUD_KEYS, where)
    name = table.get("name", f"cloud {index + 1}")
    shape = table.get("shape", "person")
    if shape not in CLOUD_SHAPES:
        raise ScenarioError(f"{where}.shape must be one of {list(CLOUD_SHAPES)}, got {shape!r}")
    n_points = table.get("points", 2000)
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 1:
        raise ScenarioError(f"{where}.points must be a whole number >= 1, got {n_points!r}")
    waypoints, times = _timing(table, where, duration)
    return CloudSource(waypoints, times, shape, n_points, str(name))


def _scene_bodies(table: dict[str, Any], duration: float) -> tuple[Obstacle, ...]:
    """``[[environment.bodies]]``: a mocap body's name and the timing law of its position."""
    entries = table.get("bodies", [])
    if not isinstance(entries, list):
        raise ScenarioError("environment.bodies must be an array of tables [[environment.bodies]]")
    out = []
    for i, entry in enumerate(entries):
        where = f"environment.bodies[{i}]"
        if not isinstance(entry, dict):
            raise ScenarioError(f"{where} must be a table")
        _check_keys(entry, _BODY_KEYS, where)
        body = entry.get("body")
        if not isinstance(body, str) or not body:
            raise ScenarioError(f"{where}.body must name a mocap body of the scene, got {body!r}")
        waypoints, times = _timing(entry, where, duration)
        out.append(Obstacle(waypoints, times, body))
    if out and "mjcf" not in table:
        raise ScenarioError("environment.bodies needs environment.mjcf, the scene they are in")
    return tuple(out)


def _environment(raw: dict[str, Any], folder: Path | None) -> tuple[Path | None, float | None]:
    """``[environment]``: the scene file (relative to the scenario's folder) and the voxel."""
    table = raw.get("environment", {})
    if not isinstance(table, dict):
        raise ScenarioError("[environment] must be a table")
    _check_keys(table, _ENVIRONMENT_KEYS, "[environment]")
    voxel = None
    if "voxel" in table:
        voxel = _number(table["voxel"], "environment.voxel", positive=True)
    if "mjcf" not in table:
        return None, voxel
    mjcf = table["mjcf"]
    if not isinstance(mjcf, str) or not mjcf:
        raise ScenarioError(f"environment.mjcf must be a file name, got {mjcf!r}")
    path = Path(mjcf) if folder is None else folder / mjcf
    if not path.is_file():
        raise ScenarioError(f"environment.mjcf: scene file not found: {path}")
    return path, voxel


def _controller(raw: dict[str, Any]) -> dict[str, Any]:
    table = raw.get("controller", {})
    if not isinstance(table, dict):
        raise ScenarioError("[controller] must be a table")
    _check_keys(table, _CONTROLLER_KEYS, "[controller]")
    values: dict[str, Any] = {}
    for key, value in table.items():
        default = getattr(Params(), key)
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ScenarioError(f"controller.{key} must be true or false, got {value!r}")
            values[key] = value
        elif isinstance(default, str):
            values[key] = str(value)
        else:
            values[key] = _number(value, f"controller.{key}")
    zones = raw.get("zones", {})
    if not isinstance(zones, dict):
        raise ScenarioError("[zones] must be a table")
    _check_keys(zones, _ZONE_KEYS, "[zones]")
    if "enabled" in zones:
        if not isinstance(zones["enabled"], bool):
            raise ScenarioError("zones.enabled must be true or false")
        values["zones"] = zones["enabled"]
    for key, name in (
        ("zone1_distance", "zone1_distance"),
        ("zone2_distance", "zone2_distance"),
        ("w_mp", "zone2_w_mp"),
        ("w_a", "zone2_w_a"),
        ("blend", "zone_blend"),
    ):
        if key in zones:
            values[name] = _number(zones[key], f"zones.{key}", positive=True)
    return values


def _parse(raw: dict[str, Any], name: str, folder: Path | None = None) -> Scenario:
    _check_keys(raw, _TOP_KEYS, "the top level")
    for key in ("duration", "start", "target"):
        if key not in raw:
            raise ScenarioError(f"missing required key '{key}'")
    duration = _number(raw["duration"], "duration", positive=True)
    dt = _number(raw.get("dt", 0.002), "dt", positive=True)
    if dt > duration:
        raise ScenarioError(f"dt = {dt} s must not exceed duration = {duration} s")
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ScenarioError(f"description must be a string, got {description!r}")
    ee_start = _pose(raw["start"], "start", _START_KEYS)
    ee_target = _pose(raw["target"], "target", _TARGET_KEYS)
    tolerance = _number(raw["target"].get("tolerance", 0.01), "target.tolerance", positive=True)
    base_xy = _vector(raw["start"].get("base_position", [0.0, 0.0]), 2, "start.base_position")
    base_yaw = _number(raw["start"].get("base_yaw_deg", 0.0), "start.base_yaw_deg")
    base_start = np.array([base_xy[0], base_xy[1], np.radians(base_yaw)])
    arm_q = None
    if "arm_q" in raw["start"]:
        value = raw["start"]["arm_q"]
        if not isinstance(value, list):
            raise ScenarioError(f"start.arm_q must be a list of joint angles in rad, got {value!r}")
        arm_q = check_arm_q(np.array([_number(v, "start.arm_q") for v in value]))
    settle = _number(raw.get("settle", 0.0), "settle")
    if settle < 0.0:
        raise ScenarioError(f"settle = {settle} s must be >= 0")
    obstacles_raw = raw.get("obstacles", [])
    if not isinstance(obstacles_raw, list):
        raise ScenarioError("obstacles must be an array of tables [[obstacles]]")
    obstacles = tuple(_obstacle(o, i, duration) for i, o in enumerate(obstacles_raw))
    clouds_raw = raw.get("clouds", [])
    if not isinstance(clouds_raw, list):
        raise ScenarioError("clouds must be an array of tables [[clouds]]")
    clouds = tuple(_cloud(c, i, duration) for i, c in enumerate(clouds_raw))
    environment, voxel = _environment(raw, folder)
    environment_table = raw.get("environment", {})
    scene_bodies = _scene_bodies(environment_table, duration)
    values = _controller(raw)
    try:
        params = Params(**values)
    except InvalidInputError as exc:
        raise ScenarioError(str(exc)) from None
    check_params(params)
    check_dt(dt, params)
    return Scenario(
        name=name,
        description=description,
        duration=duration,
        dt=dt,
        ee_start=ee_start,
        ee_target=ee_target,
        base_start=base_start,
        params=params,
        obstacles=obstacles,
        settle=settle,
        arm_q=arm_q,
        goal_tolerance=tolerance,
        environment=environment,
        voxel=voxel,
        clouds=clouds,
        scene_bodies=scene_bodies,
    )
