"""Scenarios: TOML files describing the start, the target, the obstacles and the parameters of a run."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScenarioError, unknown_name
from .params import Params

_TOP_KEYS = {"description", "duration", "dt", "start", "target", "controller", "zones", "obstacles"}
_POSE_KEYS = {"position", "zyz_deg"}
_TARGET_KEYS = _POSE_KEYS | {"tolerance"}
_START_KEYS = _POSE_KEYS | {"base_position", "base_yaw_deg"}
_ZONE_KEYS = {"enabled", "zone1_distance", "zone2_distance", "w_mp", "w_a"}
_OBSTACLE_KEYS = {"start", "end", "waypoints", "times", "name"}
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
    """

    waypoints: np.ndarray
    times: np.ndarray
    name: str = ""

    def position(self, t: float) -> np.ndarray:
        """(3,) position in [m] at time t [s] (held at the ends)."""
        return np.array([np.interp(t, self.times, self.waypoints[:, i]) for i in range(3)])

    def velocity(self, t: float) -> np.ndarray:
        """(3,) velocity in [m/s] at time t [s] (zero outside the waypoint times)."""
        if len(self.times) < 2 or t < self.times[0] or t >= self.times[-1]:
            return np.zeros(3)
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        dt = self.times[k + 1] - self.times[k]
        return (self.waypoints[k + 1] - self.waypoints[k]) / dt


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
        goal_tolerance: Final end-effector position error in [m] under which the target
            counts as reached (``[target] tolerance``; default 1 cm).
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
    goal_tolerance: float = 0.01

    def obstacle_state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) positions [m] and (n, 3) velocities [m/s] of the obstacles at t [s]."""
        if not self.obstacles:
            return np.zeros((0, 3)), np.zeros((0, 3))
        pos = np.array([o.position(t) for o in self.obstacles])
        vel = np.array([o.velocity(t) for o in self.obstacles])
        return pos, vel

    def with_dt(self, dt: float) -> Scenario:
        """The same scenario with another control period in [s]."""
        if not np.isfinite(dt) or dt <= 0 or dt > self.duration:
            raise ScenarioError(f"dt must be in (0, duration = {self.duration}] s, got {dt!r}")
        return dataclasses.replace(self, dt=float(dt))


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
        ScenarioError: for a malformed file (the message names the file and the key).
    """
    path = Path(name_or_path)
    if not path.is_file():
        candidate = scenario_dir() / f"{name_or_path}.toml"
        if not candidate.is_file():
            raise unknown_name("scenario", str(name_or_path), list_scenarios())
        path = candidate
    try:
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc
    return _parse(raw, path)


# ------------------------------------------------------------------------ parsing
def _check_keys(table: dict[str, Any], allowed: set[str], where: str, path: Path) -> None:
    extra = set(table) - allowed
    if extra:
        raise ScenarioError(
            f"{path}: unknown key(s) {sorted(extra)} in {where}; allowed keys: {sorted(allowed)}"
        )


def _number(value: Any, key: str, path: Path, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise ScenarioError(f"{path}: {key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise ScenarioError(f"{path}: {key} must be > 0, got {value!r}")
    return float(value)


def _vector(value: Any, size: int, key: str, path: Path) -> np.ndarray:
    if not isinstance(value, list) or len(value) != size:
        raise ScenarioError(f"{path}: {key} must be a list of {size} numbers, got {value!r}")
    return np.array([_number(v, key, path) for v in value])


def _pose(table: Any, key: str, path: Path, allowed: set[str]) -> np.ndarray:
    if not isinstance(table, dict) or "position" not in table:
        raise ScenarioError(f"{path}: [{key}] must be a table with position = [x, y, z] (m)")
    _check_keys(table, allowed, f"[{key}]", path)
    position = _vector(table["position"], 3, f"{key}.position", path)
    zyz = _vector(table.get("zyz_deg", [180.0, 180.0, 0.0]), 3, f"{key}.zyz_deg", path)
    return np.concatenate([position, np.radians(zyz)])


def _obstacle(table: Any, index: int, duration: float, path: Path) -> Obstacle:
    where = f"obstacles[{index}]"
    if not isinstance(table, dict):
        raise ScenarioError(f"{path}: {where} must be a table")
    _check_keys(table, _OBSTACLE_KEYS, where, path)
    name = str(table.get("name", f"obstacle {index + 1}"))
    if "waypoints" in table:
        if "start" in table or "end" in table:
            raise ScenarioError(
                f"{path}: {where}: give either start/end or waypoints/times, not both"
            )
        points = table["waypoints"]
        if not isinstance(points, list) or not points:
            raise ScenarioError(f"{path}: {where}.waypoints must be a non-empty list of [x, y, z]")
        waypoints = np.array([_vector(p, 3, f"{where}.waypoints", path) for p in points])
        if "times" not in table:
            raise ScenarioError(f"{path}: {where}.times is required with waypoints (s)")
        times = _vector(table["times"], len(points), f"{where}.times", path)
        if np.any(np.diff(times) <= 0):
            raise ScenarioError(
                f"{path}: {where}.times must increase strictly, got {times.tolist()}"
            )
        return Obstacle(waypoints, times, name)
    if "start" not in table:
        raise ScenarioError(f"{path}: {where} needs start = [x, y, z] (m) or waypoints")
    if "times" in table:
        raise ScenarioError(
            f"{path}: {where}.times is only allowed with waypoints; a start/end obstacle moves "
            "over the whole duration"
        )
    start = _vector(table["start"], 3, f"{where}.start", path)
    end = _vector(table.get("end", table["start"]), 3, f"{where}.end", path)
    return Obstacle(np.array([start, end]), np.array([0.0, duration]), name)


def _controller(raw: dict[str, Any], path: Path) -> dict[str, Any]:
    table = raw.get("controller", {})
    if not isinstance(table, dict):
        raise ScenarioError(f"{path}: [controller] must be a table")
    _check_keys(table, _CONTROLLER_KEYS, "[controller]", path)
    values: dict[str, Any] = {}
    for key, value in table.items():
        default = getattr(Params(), key)
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ScenarioError(
                    f"{path}: controller.{key} must be true or false, got {value!r}"
                )
            values[key] = value
        elif isinstance(default, str):
            values[key] = str(value)
        else:
            values[key] = _number(value, f"controller.{key}", path)
    zones = raw.get("zones", {})
    if not isinstance(zones, dict):
        raise ScenarioError(f"{path}: [zones] must be a table")
    _check_keys(zones, _ZONE_KEYS, "[zones]", path)
    if "enabled" in zones:
        if not isinstance(zones["enabled"], bool):
            raise ScenarioError(f"{path}: zones.enabled must be true or false")
        values["zones"] = zones["enabled"]
    for key, name in (
        ("zone1_distance", "zone1_distance"),
        ("zone2_distance", "zone2_distance"),
        ("w_mp", "zone2_w_mp"),
        ("w_a", "zone2_w_a"),
    ):
        if key in zones:
            values[name] = _number(zones[key], f"zones.{key}", path, positive=True)
    return values


def _parse(raw: dict[str, Any], path: Path) -> Scenario:
    _check_keys(raw, _TOP_KEYS, "the top level", path)
    for key in ("duration", "start", "target"):
        if key not in raw:
            raise ScenarioError(f"{path}: missing required key '{key}'")
    duration = _number(raw["duration"], "duration", path, positive=True)
    dt = _number(raw.get("dt", 0.002), "dt", path, positive=True)
    if dt > duration:
        raise ScenarioError(f"{path}: dt = {dt} s must not exceed duration = {duration} s")
    ee_start = _pose(raw["start"], "start", path, _START_KEYS)
    ee_target = _pose(raw["target"], "target", path, _TARGET_KEYS)
    tolerance = _number(raw["target"].get("tolerance", 0.01), "target.tolerance", path, True)
    base_xy = _vector(raw["start"].get("base_position", [0.0, 0.0]), 2, "start.base_position", path)
    base_yaw = _number(raw["start"].get("base_yaw_deg", 0.0), "start.base_yaw_deg", path)
    base_start = np.array([base_xy[0], base_xy[1], np.radians(base_yaw)])
    obstacles_raw = raw.get("obstacles", [])
    if not isinstance(obstacles_raw, list):
        raise ScenarioError(f"{path}: obstacles must be an array of tables [[obstacles]]")
    obstacles = tuple(_obstacle(o, i, duration, path) for i, o in enumerate(obstacles_raw))
    try:
        params = Params(**_controller(raw, path))
    except ValueError as exc:
        raise ScenarioError(f"{path}: {exc}") from exc
    return Scenario(
        name=path.stem,
        description=str(raw.get("description", "")),
        duration=duration,
        dt=dt,
        ee_start=ee_start,
        ee_target=ee_target,
        base_start=base_start,
        params=params,
        obstacles=obstacles,
        goal_tolerance=tolerance,
    )
