"""Closed-loop simulation on a uniform clock: the controller, exact integration, logs and metrics."""

from __future__ import annotations

import itertools
import json
import time
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numba
import numpy as np
from tqdm import tqdm

from ._jit import array_in, kernel
from .control.situation import Situation
from .control.solution import Status
from .controller import Controller, initial_configuration
from .errors import InvalidInputError
from .geometry.rotations import pose_to_vector_into
from .motion import motion_metrics
from .robot import Robot
from .scenario import Scenario, load_scenario
from .verdict import verdict

ZONE_NAMES = {1: "base only", 2: "base priority", 3: "equal weights"}

#: Unit of every entry of :attr:`Result.metrics` ("" for counts and codes).
METRIC_UNITS = {
    "L_planned": "m",
    "L_effective": "m",
    "delta_L": "m",
    "ee_speed_max": "m/s",
    "v_max": "m/s",
    "omega_max": "rad/s",
    "qdot_max": "rad/s",
    "path_deviation_max": "m",
    "min_distance": "m",
    "min_margin_to_r_min": "m",
    "damper_slack_max": "m/s",
    "final_position_error": "m",
    "stop_ticks": "",
    "saturated_ticks": "",
    "fallback_ticks": "",
    "exits_relaxed_ticks": "",
    "dampers_relaxed_ticks": "",
    "lateral_residual_max": "m/s",
    "ticks": "",
    "tick_us_median": "µs",
    "tick_us_p99": "µs",
    "zone_sequence": "",
    "acc_v_max": "m/s²",
    "acc_omega_max": "rad/s²",
    "acc_qdot_max": "rad/s²",
    "jerk_rms": "1/s",
    "chatter_ticks": "",
    "heading_range": "deg",
    "min_self_distance": "m",
}


@dataclass(frozen=True)
class Result:
    """A run: its scenario name, solver, metrics (SI units), per-tick log arrays and verdict.

    Attributes:
        failures: Why the run failed, one reason with its figures per entry; empty if it
            succeeded.
    """

    scenario: str
    solver: str
    backend: str
    metrics: dict[str, float]
    log: dict[str, np.ndarray]
    failures: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Whether the run succeeded (no failure)."""
        return not self.failures

    def record(self, files: Sequence[str] = ()) -> dict[str, object]:
        """The one output schema of a run (``mmqp run --json``, metrics.json, sweeps).

        ``{"scenario", "solver", "backend", "metrics": {...}, "ok", "failures"}`` (and
        ``files`` when given): counts as integers, non-finite values as null, ``backend`` null
        for the closed form.
        """
        metrics = {
            key: (int(value) if METRIC_UNITS.get(key) == "" and value is not None else value)
            for key, value in json_safe(self.metrics).items()
        }
        record: dict[str, object] = {
            "scenario": self.scenario,
            "solver": self.solver,
            "backend": None if self.solver == "closed_form" else self.backend,
            "metrics": metrics,
            "ok": self.ok,
            "failures": list(self.failures),
        }
        if files:
            record["files"] = list(files)
        return record

    def save(self, folder: str | Path) -> Path:
        """Write ``metrics.json`` (:meth:`record`) and ``log.npz`` into ``folder`` (created).

        Returns:
            The folder.
        """
        folder = Path(folder)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / "metrics.json").write_text(json.dumps(self.record(), indent=2) + "\n")
            save_npz(folder / "log.npz", self.log)
        except OSError as exc:
            raise InvalidInputError(f"cannot write results to '{folder}': {exc}") from exc
        return folder


#: zlib level of ``log.npz``: 1 compresses a log's floats as well as numpy's default (6) does
#: (within 0.3 %), in two thirds of the time.
NPZ_LEVEL = 1


def save_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed(path, **arrays)`` at zlib level :data:`NPZ_LEVEL` (``np.load``
    reads it as any .npz)."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=NPZ_LEVEL) as archive:
        for key, array in arrays.items():
            with archive.open(f"{key}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)


#: Default memory limit of a run's log in [bytes]: ~4 million ticks with 3 obstacles
#: (512 bytes a tick; Example 3, 15 001 ticks, takes 7.7 MB).
MAX_LOG_BYTES = 2 * 1024**3


#: Log keys holding integer codes (zone, status); every other entry is stored as float.
INTEGER_LOG_KEYS = frozenset({"zone", "status"})


class RunLog:
    """Per-tick log arrays, allocated for every tick of the run at the first record (or by
    :meth:`allocate`).

    The memory a run takes is thus known, and refused when too large, before it runs; the
    loop then writes in place (no list growth, no copy at the end).

    Args:
        ticks: How many ticks the log holds.
        max_bytes: Refuse, at the allocation, a log larger than this in [bytes].
        name: The run's name (for the error message).
    """

    def __init__(self, ticks: int, max_bytes: int = MAX_LOG_BYTES, name: str = "run") -> None:
        self.ticks, self.max_bytes, self.name = ticks, max_bytes, name
        self.arrays: dict[str, np.ndarray] = {}

    def record(self, k: int, **values: Any) -> None:
        """Write tick ``k``'s values (scalars or arrays of fixed shape) into the log."""
        if not self.arrays:
            self.allocate(values)
        for key, value in values.items():
            self.arrays[key][k] = value

    def allocate(self, first: dict[str, Any]) -> None:
        """Allocate the log for values of the shapes of ``first`` (one tick's, by key), done
        by the first :meth:`record` otherwise (:func:`simulate` allocates it before its loop
        and writes each tick's floats as one row, :func:`_log_row`).

        Raises:
            InvalidInputError: for a log larger than ``max_bytes``.
        """
        samples = {key: np.asarray(value) for key, value in first.items()}
        size = self.ticks * sum(sample.nbytes for sample in samples.values())
        if size > self.max_bytes:
            raise InvalidInputError(
                f"{self.name}: the log of {self.ticks} ticks would take {size / 1e6:.1f} MB, "
                f"more than the limit of {self.max_bytes / 1e6:.1f} MB; use a longer dt or a "
                "shorter duration, or raise max_log_bytes"
            )
        # Integers only where they are codes: a value that is an int at the first tick (a gain
        # of 0, say) must not truncate the floats that follow.
        self.arrays = {
            key: np.empty(
                (self.ticks, *sample.shape),
                dtype=np.int64 if key in INTEGER_LOG_KEYS else np.result_type(sample, np.float64),
            )
            for key, sample in samples.items()
        }


#: The keys of a run's log (:attr:`Result.log`, besides the reshaped ``margin`` and
#: ``obstacle_r_min``), in its order.
LOG_KEYS = (
    "t",
    "q",
    "u",
    "ee_pose",
    "base_pose",
    "min_distance",
    "ee_distance",
    "r_min",
    "r",
    "r_m",
    "a_v",
    "a_h",
    "a_e",
    "zone",
    "status",
    "obstacles",
    "p_r",
    "ee_velocity",
    "tick_us",
    "lateral_residual",
    "margin",
    "obstacle_r_min",
    "damper_slack",
)

#: The log's float columns, in the order of a row of :func:`_log_row`.
FLOAT_LOG_KEYS = tuple(key for key in LOG_KEYS if key not in INTEGER_LOG_KEYS)

#: How many ticks' obstacle states :func:`simulate` computes at a time.
STATE_BLOCK = 1024


#: Integer codes of :attr:`Command.status` in ``log["status"]``.
STATUS_CODES = {status.value: status.code for status in Status}


def json_safe(metrics: dict[str, float]) -> dict[str, float | None]:
    """Metrics with non-finite values (e.g. min_distance without obstacles: inf) as None."""
    return {k: (float(v) if np.isfinite(v) else None) for k, v in metrics.items()}


def simulate(
    scenario: Scenario | str | Path,
    solver: str = "closed_form",
    backend: str = "daqp",
    robot: Robot | None = None,
    progress: bool = False,
    max_log_bytes: int = MAX_LOG_BYTES,
) -> Result:
    """Run a scenario closed-loop and return its metrics and log.

    The obstacles, the references and the integration share one uniform clock
    t_k = k·dt, k = 0 … round(T/dt); the state advances with :meth:`Robot.integrate`.

    Args:
        scenario: A :class:`Scenario`, a shipped scenario name or a TOML path.
        solver: ``"closed_form"``, ``"qp_equivalent"`` or ``"qp"``.
        backend: QP backend name (QP solvers).
        robot: The robot; the paper's MiR100 + UR10 if omitted.
        progress: Show a progress bar.
        max_log_bytes: Refuse, before the first tick, a run whose log (preallocated for every
            tick) would take more than this many bytes of memory.

    Raises:
        InvalidInputError: for a log larger than ``max_log_bytes``.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    controller = Controller.from_scenario(scenario, robot, solver=solver, backend=backend)
    robot = controller.robot
    q = initial_configuration(robot, scenario)
    n = scenario.ticks - 1  # t = 0 … T + settle
    radius, n_given = scenario.obstacle_radius, len(scenario.obstacles)
    surroundings, dt = scenario.has_surroundings, scenario.dt
    n_obstacles = n_given + surroundings
    log = RunLog(n + 1, max_log_bytes, scenario.name)
    log.allocate(tick_shapes(q, robot.nu, n_given, n_obstacles))
    arrays = log.arrays
    zones, codes = arrays["zone"], arrays["status"]
    # Each tick's floats go into one row of a block of STATE_BLOCK ticks (one compiled call,
    # one stretch of memory a tick), copied into the log's columns when the block is full.
    widths = [arrays[key][0].size for key in FLOAT_LOG_KEYS]
    block = np.empty((STATE_BLOCK, sum(widths)))
    ends = np.cumsum(widths).tolist()
    spans = [
        (arrays[key], end - w, end)
        for key, w, end in zip(FLOAT_LOG_KEYS, widths, ends, strict=True)
    ]
    scene = controller.surroundings.scene
    step, integrate = controller.step, robot.integrate
    states = obstacle_states(scenario, n + 1)
    if progress:  # the bar's iterator only when it shows
        states = tqdm(states, total=n + 1, desc=scenario.name, unit="tick", mininterval=0.5)
    for k, (obstacles, velocities, bodies) in enumerate(states):
        t = k * dt
        points, points_velocity = scenario.cloud_state(t)
        for name, position, velocity in bodies:  # the scene's mocap bodies along their laws
            scene.move(name, position, velocity)  # type: ignore[union-attr]
        start = time.perf_counter()
        cmd = step(q, t, obstacles, velocities, points, radius, points_velocity)
        tick_us = (time.perf_counter() - start) * 1e6
        info = cmd.info
        sit = info["situation"]
        critical = sit.critical  # the closed form's critical pair, logged for every solver
        radii = critical.radii
        distances, r_mins = surroundings_columns(sit, n_given, surroundings)
        u = cmd.u
        row = k % STATE_BLOCK
        _log_row(
            block[row],
            t,
            q,
            u,
            sit.T_ee,
            critical.distance,
            critical.distance_ee,
            radii.r_min,
            radii.r,
            radii.r_m,
            critical.a_v,
            critical.a_h,
            critical.a_e,
            obstacles,
            critical.p_r,
            sit.jac_ee.dot(u),  # J·u: the BLAS gemv of @, with less dispatch
            tick_us,
            cmd.residuals.lateral,
            distances,
            r_mins,
            info.get("damper_slack", 0.0),
        )
        zones[k], codes[k] = sit.zone, cmd.status.code
        if row == STATE_BLOCK - 1 or k == n:  # the block's rows into the columns
            first = k - row
            for column, a, b in spans:
                column[first : k + 1] = block[: row + 1, a:b].reshape(column[first : k + 1].shape)
        if k < n:
            q = integrate(q, u, dt, check=False)  # both checked already
    metrics = compute_metrics(scenario, arrays)
    metrics["min_self_distance"] = min_self_distance(robot, arrays["q"])
    failures = verdict(scenario, arrays, metrics, robot)
    return Result(scenario.name, solver, backend, metrics, arrays, failures)


def tick_shapes(q: np.ndarray, nu: int, n_given: int, n_obstacles: int) -> dict[str, np.ndarray]:
    """Zeros of the shapes of one tick's log entries (:data:`LOG_KEYS`, ints for the codes)
    for a configuration like ``q``, ``nu`` inputs, ``n_given`` obstacles and ``n_obstacles``
    margins (the surroundings' column besides)."""
    shapes = {
        "q": q.shape,
        "u": (nu,),
        "ee_pose": (6,),
        "base_pose": (3,),
        "obstacles": (n_given, 3),
        "p_r": (3,),
        "ee_velocity": (6,),
        "margin": (n_obstacles,),
        "obstacle_r_min": (n_obstacles,),
    }
    return {
        key: np.zeros(shapes.get(key, ()), dtype=np.int64 if key in INTEGER_LOG_KEYS else float)
        for key in LOG_KEYS
    }


_F8, _IN1, _IN2 = numba.float64, array_in(1), array_in(2)


@kernel(
    numba.void(
        numba.float64[::1], _F8, _IN1, _IN1, _IN2, *(_F8,) * 8, _IN2, _IN1, _IN1, _F8, _F8,
        _IN1, _IN1, _F8,
    )
)  # fmt: skip
def _log_row(
    row: np.ndarray,
    t: float,
    q: np.ndarray,
    u: np.ndarray,
    T_ee: np.ndarray,
    min_distance: float,
    ee_distance: float,
    r_min: float,
    r: float,
    r_m: float,
    a_v: float,
    a_h: float,
    a_e: float,
    obstacles: np.ndarray,
    p_r: np.ndarray,
    ee_velocity: np.ndarray,
    tick_us: float,
    lateral_residual: float,
    distance: np.ndarray,
    obstacle_r_min: np.ndarray,
    damper_slack: float,
) -> None:  # pragma: no cover (compiled)
    """One tick's floats written into ``row`` in the order of :data:`FLOAT_LOG_KEYS`: the
    values as they are, but ``ee_pose`` (:func:`~mmqp.geometry.rotations.pose_to_vector` of
    ``T_ee``), ``base_pose`` (q's first three) and ``margin`` (``distance`` − r_min, each
    obstacle's; :func:`surroundings_columns`)."""
    # the arrays' entries, and 21 floats: t, ee_pose (6), base_pose (3), the eight scalars
    # from min_distance to a_e, tick_us, lateral_residual and damper_slack
    size = q.size + u.size + obstacles.size + p_r.size + ee_velocity.size + distance.size
    if size + obstacle_r_min.size + 21 != row.size or distance.size != obstacle_r_min.size:
        raise ValueError("a tick's values do not fit the log's row")
    row[0] = t
    i = 1
    for x in q:
        row[i] = x
        i += 1
    for x in u:
        row[i] = x
        i += 1
    pose_to_vector_into(T_ee, row[i : i + 6])
    i += 6
    row[i], row[i + 1], row[i + 2] = q[0], q[1], q[2]
    row[i + 3], row[i + 4], row[i + 5], row[i + 6] = min_distance, ee_distance, r_min, r
    row[i + 7], row[i + 8], row[i + 9], row[i + 10] = r_m, a_v, a_h, a_e
    i += 11
    for j in range(obstacles.shape[0]):
        for m in range(3):
            row[i] = obstacles[j, m]
            i += 1
    for x in p_r:
        row[i] = x
        i += 1
    for x in ee_velocity:
        row[i] = x
        i += 1
    row[i], row[i + 1] = tick_us, lateral_residual
    i += 2
    for j in range(distance.size):
        row[i] = distance[j] - obstacle_r_min[j]  # Situation.obstacle_margin's difference
        i += 1
    for x in obstacle_r_min:
        row[i] = x
        i += 1
    row[i] = damper_slack


def obstacle_states(
    scenario: Scenario, ticks: int
) -> Iterator[tuple[np.ndarray, np.ndarray, list[tuple[str, np.ndarray, np.ndarray]]]]:
    """Each tick's obstacle positions (n, 3) [m] and velocities (n, 3) [m/s], and each scene
    mocap body's name, position and velocity, at t_k = k·dt for k = 0 … ticks − 1: the
    scenario's :meth:`~Scenario.obstacle_state` and its bodies' states, computed
    :data:`STATE_BLOCK` ticks at a time."""
    for first in range(0, ticks, STATE_BLOCK):
        times = np.arange(first, min(first + STATE_BLOCK, ticks)) * scenario.dt
        positions, velocities = scenario.obstacle_states(times)
        bodies = [(body.name, *body.states(times)) for body in scenario.scene_bodies]
        if not bodies:  # the rows as they are, and one empty list of bodies for every tick
            yield from zip(positions, velocities, itertools.repeat([]))
            continue
        for i in range(len(times)):
            yield positions[i], velocities[i], [(name, p[i], v[i]) for name, p, v in bodies]


def surroundings_columns(
    sit: Situation, n_given: int, surroundings: bool
) -> tuple[np.ndarray, np.ndarray]:
    """The tick's distances and r_min [m] whose differences the log's margins are: the given
    obstacles', then (with a scene or a cloud) one column for all the surroundings' points,
    where their margin is least (inf and 0 when none is near). The log's columns stay fixed
    while the surroundings' points come and go."""
    distance, r_min = sit.obstacle_distance, sit.obstacle_r_min
    if not surroundings:
        return distance, r_min
    rest = sit.obstacle_margin[n_given:]
    k = n_given + int(np.argmin(rest)) if rest.size else -1
    extra = (float(distance[k]), float(r_min[k])) if rest.size else (np.inf, 0.0)
    return np.append(distance[:n_given], extra[0]), np.append(r_min[:n_given], extra[1])


#: Ticks between the ticks :func:`min_self_distance` measures every pair at.
SELF_DISTANCE_STRIDE = 32
#: Margin [m] by which a pair's lower bound must exceed the least distance found for the pair
#: to be left unmeasured at a tick (covers the rounding of the bound and of MuJoCo's distance).
SELF_DISTANCE_SLACK = 1e-4


def min_self_distance(robot: Robot, q_log: np.ndarray) -> float:
    """The least surface distance in [m] over the ticks between the robot's self-collision
    pairs (:data:`~mmqp.tasks.self_collision_limit.UR10_SELF_PAIRS`; inf for a robot
    without them), measured whichever the solver (the closed form has no such damper).

    Every pair is measured every :data:`SELF_DISTANCE_STRIDE` ticks; in between, a pair whose
    distance cannot be below the least found (by the limit's ``levers``, from the ticks
    measured before and after) is not measured: the result is the least of every tick's
    distances all the same, only cheaper.
    """
    from .tasks.self_collision_limit import UR10_SELF_PAIRS, SelfCollisionLimit

    try:
        pairs = SelfCollisionLimit(robot.model, np.ones(robot.nu), UR10_SELF_PAIRS, 0.05, 1e3)
    except KeyError:  # UnknownNameError: another robot
        return float("inf")
    # The geoms' poses alone (mj_kinematics), in an MjData of its own: the log's q are the
    # run's own, finite, and the robot's kinematics stay where the run left them.
    model, data = robot.model, mujoco.MjData(robot.model)
    geom = mujoco.mjtObj.mjOBJ_GEOM
    ids = [
        (mujoco.mj_name2id(model, geom, a), mujoco.mj_name2id(model, geom, b))
        for a, b in pairs.pairs
    ]
    levers = pairs.levers

    def measure(q: np.ndarray) -> np.ndarray:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        return pairs.distances(model, data)

    q_log = np.asarray(q_log, dtype=float)
    if not len(q_log):
        return float("inf")
    if model.nq != model.nv:  # a ball or free joint: the levers bound Δq, not q's differences
        return float(np.array([measure(q) for q in q_log]).min())
    marks = np.unique(np.append(np.arange(0, len(q_log), SELF_DISTANCE_STRIDE), len(q_log) - 1))
    at_marks = np.array([measure(q) for q in q_log[marks]])
    least = float(at_marks.min())
    for i, (a, b) in enumerate(itertools.pairwise(marks.tolist())):
        between = q_log[a + 1 : b]  # a pair's distance moves by at most levers·|Δq| [m]
        lower = np.maximum(
            at_marks[i] - np.abs(between - q_log[a]) @ levers,
            at_marks[i + 1] - np.abs(between - q_log[b]) @ levers,
        )
        near = lower <= least + SELF_DISTANCE_SLACK
        for k in np.flatnonzero(near.any(axis=1)).tolist():
            data.qpos[:] = between[k]
            mujoco.mj_kinematics(model, data)
            for p in np.flatnonzero(near[k]).tolist():
                g1, g2 = ids[p]
                least = min(least, mujoco.mj_geomDistance(model, data, g1, g2, pairs.r, None))
    return float(least)


def segment_deviation(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(n,) distance in [m] of each point from the segment start–end (the planned tool path)."""
    line = end - start
    length_sq = float(line @ line)
    s = (
        np.zeros(len(points))
        if length_sq == 0.0
        else np.clip((points - start) @ line / length_sq, 0, 1)
    )
    return np.linalg.norm(points - (start + s[:, None] * line), axis=1)


def compute_metrics(scenario: Scenario, log: dict[str, np.ndarray]) -> dict[str, float]:
    """The paper's table metrics (Tables 4–6, 8, 10), run statistics and the motion-quality
    metrics (:func:`mmqp.motion.motion_metrics`), SI units.

    ``min_margin_to_r_min`` is the least, over ticks and obstacles, of an obstacle's distance
    minus its own r_min (``log["margin"]``; inf without obstacles); ``damper_slack_max`` the
    largest damper relaxation of any tick in [m/s] (0 for the closed form);
    ``exits_relaxed_ticks`` and ``dampers_relaxed_ticks`` count the ticks of either status
    (the exits alone relaxed, every braking damper held; every damper relaxed).
    """
    position = log["ee_pose"][:, :3]
    u = log["u"]
    planned = float(np.linalg.norm(scenario.ee_target[:3] - scenario.ee_start[:3]))
    effective = float(np.sum(np.linalg.norm(np.diff(position, axis=0), axis=1)))
    zones = log["zone"]
    order = zones[np.flatnonzero(np.diff(zones, prepend=zones[:1] - 1))].tolist()  # each new zone
    has_obstacles = log["obstacles"].ndim == 3 and log["obstacles"].shape[1] > 0
    has_obstacles = has_obstacles or scenario.has_surroundings
    d_min = float(np.min(log["min_distance"])) if has_obstacles else float("inf")
    margin = float(np.min(log["margin"])) if log["margin"].size else float("inf")
    line = segment_deviation(position, scenario.ee_start[:3], scenario.ee_target[:3])
    return {
        "L_planned": planned,
        "L_effective": effective,
        "delta_L": effective - planned,
        "ee_speed_max": float(np.max(np.linalg.norm(log["ee_velocity"][:, :3], axis=1))),
        "v_max": float(np.max(np.abs(u[:, 0]))),
        "omega_max": float(np.max(np.abs(u[:, 1]))),
        "qdot_max": float(np.max(np.abs(u[:, 2:]))),
        "path_deviation_max": float(np.max(line)),
        "min_distance": d_min,
        "min_margin_to_r_min": margin,
        "damper_slack_max": float(np.max(log["damper_slack"])),
        "final_position_error": float(np.linalg.norm(position[-1] - scenario.ee_target[:3])),
        "stop_ticks": int(np.sum(log["status"] == STATUS_CODES["stop"])),
        "saturated_ticks": int(np.sum(log["status"] == STATUS_CODES["saturated"])),
        "fallback_ticks": int(np.sum(log["status"] >= STATUS_CODES["hold_relaxed"])),
        "exits_relaxed_ticks": int(np.sum(log["status"] == STATUS_CODES["exits_relaxed"])),
        "dampers_relaxed_ticks": int(np.sum(log["status"] == STATUS_CODES["dampers_relaxed"])),
        "lateral_residual_max": float(np.max(np.abs(log["lateral_residual"]))),
        "ticks": len(log["t"]),
        "tick_us_median": float(np.median(log["tick_us"])),
        "tick_us_p99": float(np.percentile(log["tick_us"], 99)),
        "zone_sequence": float("".join(str(z) for z in order)) if order else 0.0,
        **motion_metrics(u, log["base_pose"][:, 2], scenario.dt, scenario.params),
    }
