"""The damper stage's compiled helpers give the bits of the plain-float formulas they replace."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace
from typing import Any

import numpy as np

from mmqp import Robot
from mmqp.control import dampers
from mmqp.control.situation import smooth_step
from mmqp.tasks.damper_limit import DamperPair


def _lag_reverse_in_floats(
    error: np.ndarray, jac_ee: np.ndarray, theta: float, beyond_turn: bool
) -> float:
    """:func:`mmqp.control.dampers._lag_reverse` in Python's floats (as it was written)."""
    hx, hy = math.cos(theta), math.sin(theta)
    ex, ey, _ = error[:3].tolist()
    if beyond_turn:
        wx, wy = jac_ee[:2, 1].tolist()
        ww = wx * wx + wy * wy
        if ww > 1e-12:
            k = (hx * wx + hy * wy) / ww
            hx, hy = hx - k * wx, hy - k * wy
            scale = 1.0 / max(hx * hx + hy * hy, dampers.REVERSE_LAG_SIN**2)
            hx, hy = scale * hx, scale * hy
    return smooth_step(-(ex * hx + ey * hy) / dampers.REVERSE_LAG)


def test_the_lag_reverse_kernel_has_the_bits_of_plain_floats() -> None:
    rng = np.random.default_rng(7)
    for i in range(20_000):
        error = rng.normal(size=6) * rng.choice([1e-3, 0.02, 0.1, 1.0])
        jac_ee = rng.normal(size=(6, 8)) * rng.choice([1e-7, 1e-3, 1.0])
        theta = float(rng.uniform(-50.0, 50.0) if i % 2 else rng.uniform(-4.0, 4.0))
        for beyond_turn in (True, False):
            c, s = math.cos(theta), math.sin(theta)
            got = dampers._lag_reverse(error, jac_ee, c, s, beyond_turn)
            want = _lag_reverse_in_floats(error, jac_ee, theta, beyond_turn)
            assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


# --- The base's exits (exit_pairs, crossing_exits): their compiled kernels against the
# Python they replace, as it was written (each pair's every field, bit for bit).


def _base_exit_in_floats(
    robot: Any,
    sit: Any,
    o: int,
    point: np.ndarray,
    normal: np.ndarray,
    distance: float,
    r_min: float,
    r: float,
    exit_time: float,
    leeway: float = 0.0,
) -> DamperPair:
    """The exit pair :func:`mmqp.control.dampers.exit_pairs` built (as it was written)."""
    part = int(sit.proximity.distance.shape[1] - 1)
    return DamperPair(
        robot.base_body_id, point, normal, distance, sit.velocities[o], r_min, r, o, math.inf,
        part, exit_time, None, leeway,
    )  # fmt: skip


def _exit_pairs_in_floats(
    sit: Any, q: np.ndarray, robot: Any, params: Any, xi: float, dt: float
) -> list:
    """:func:`mmqp.control.dampers.exit_pairs` in Python's floats (as it was written)."""
    prox = sit.proximity
    v_z = sit.velocities[:, 2].tolist()  # [m/s]
    descending = [o for o, vz in enumerate(v_z) if vz < 0.0]
    if prox is None or not descending:
        return []
    deck = robot.base.height
    radii = [0.0] * len(v_z) if sit.obstacle_radius is None else sit.obstacle_radius.tolist()
    coming = []  # (the cheap tests first: each only leaves an obstacle out)
    for o in descending:
        (ox, oy, oz), vz, rho = sit.obstacles[o].tolist(), v_z[o], radii[o]
        h = oz - deck - rho  # a sphere's underside
        if h <= 0.0:
            continue
        r_min = float(prox.r_min[o, -1]) + dampers.DAMPER_BUFFER
        r = float(prox.r[o, -1]) + dampers.DAMPER_BUFFER
        tau = max(max(h - r_min, 0.0) / -vz, (r - r_min) / xi, dt)
        if tau < dampers.EXIT_HORIZON:
            coming.append((o, ox, oy, rho, r_min, r, tau))
    if not coming:
        return []
    x, y, theta = q[:3].tolist()
    c, s = math.cos(theta), math.sin(theta)
    edges = robot.outline_edges(params.pointed, params.alpha_mp)
    pairs = []
    for o, ox, oy, rho, r_min, r, tau in coming:
        dx, dy = ox - x, oy - y
        xl, yl = c * dx + s * dy, -s * dx + c * dy
        span = _x_span_in_floats(edges, yl)
        if span is None:
            continue
        front, rear = xl - span[1], span[0] - xl  # signed: positive beyond that end
        front, rear = front - rho, rear - rho
        distance, end, sign = (front, span[1], -1.0) if front >= rear else (rear, span[0], 1.0)
        if distance >= r:
            continue
        point = np.array([x + c * end - s * yl, y + s * end + c * yl, deck])
        normal = np.array([sign * c, sign * s, 0.0])
        tau = (
            tau * dampers.EXIT_HORIZON / (dampers.EXIT_HORIZON - tau)
        )  # 1/τ − 1/horizon: 0 at the horizon
        pairs.append(_base_exit_in_floats(robot, sit, o, point, normal, distance, r_min, r, tau))
    return pairs


def _crossing_exits_in_floats(
    sit: Any,
    q: np.ndarray,
    robot: Any,
    params: Any,
    u_max: np.ndarray,
    xi: float,
    dt: float,
    jerk_time: float = math.inf,
) -> list:
    """:func:`mmqp.control.dampers.crossing_exits` in Python's floats (as it was written)."""
    prox = sit.proximity
    if prox is None:
        return []
    deck = robot.base.height
    fast = []  # (a loop, not a comprehension: no function call of its own)
    for o, (vx, vy, _) in enumerate(sit.velocities.tolist()):
        speed = math.hypot(vx, vy)
        if speed >= dampers.CROSSING_SPEED:
            fast.append((o, vx, vy, speed))
    if not fast:
        return []
    radii = (
        [0.0] * len(sit.obstacles) if sit.obstacle_radius is None else sit.obstacle_radius.tolist()
    )
    obstacles = sit.obstacles.tolist()
    moving = []  # fast enough, and at the base's height (its underside below the deck)
    for o, vx, vy, speed in fast:
        oz, rho = obstacles[o][2], radii[o]
        if not (oz - rho >= deck or oz + rho <= 0.0):
            moving.append((o, vx, vy, speed))
    if not moving:
        return []
    x, y, theta = q[:3].tolist()
    c, s = math.cos(theta), math.sin(theta)
    vertices = robot.outline_edges(params.pointed, params.alpha_mp)[:, 0].tolist()
    v_max = float(u_max[0])
    lateral = math.sin(dampers.CROSSING_ANGLE)
    pairs = []
    for o, vx, vy, speed in moving:  # speed ≥ dampers.CROSSING_SPEED; the cheap tests first
        ox, oy, _ = obstacles[o]
        rho = radii[o]
        dx, dy = ox - x, oy - y
        oxl, oyl = c * dx + s * dy, -s * dx + c * dy  # the obstacle in the base frame
        wx, wy = (c * vx + s * vy) / speed, (-s * vx + c * vy) / speed  # ŵ, base frame
        ahead = wx * oxl + wy * oyl
        along = [wx * px + wy * py - ahead for px, py in vertices]
        if max(along) < -rho:
            continue  # the obstacle has passed the outline
        nx, ny = -wy, wx  # n̂ ⊥ ŵ
        line = nx * oxl + ny * oyl
        across = [nx * px + ny * py - line for px, py in vertices]
        r_min = float(prox.r_min[o, -1]) + dampers.DAMPER_BUFFER
        r = float(prox.r[o, -1]) + dampers.DAMPER_BUFFER
        plus, minus = min(across) - rho, -max(across) - rho  # each side's clearance
        if max(plus, minus) >= r:
            continue  # the line passes r beyond the outline: nothing to clear
        sign = 1.0 if plus >= minus else -1.0  # the side nearer across: cleared first
        if dampers.CROSSING_PASSED_IN_LANE and _lane_passed_in_floats(
            along, [sign * a - rho for a in across], rho, r
        ):
            continue
        arrival = max(min(along) - rho - r_min, 0.0) / speed
        tau = max(arrival, (r - r_min) / xi, dt)
        if tau >= dampers.EXIT_HORIZON:
            continue
        outrun = v_max * abs(wx)  # the base's sustained escape along ŵ
        if dampers.SLOW_EXITS or outrun <= 0.0:
            fade_run = 1.0
        else:
            fade_run = smooth_step((speed - 0.5 * outrun) / (0.5 * outrun))
        fade_angle = smooth_step(abs(wy) / lateral)  # abs(n̂·ĥ) = |ŵ_y|
        fade = fade_run * fade_angle
        if fade_run <= 0.0 or (fade <= 0.0 and not dampers.TURN_EXITS):
            continue
        # (read here: an obstacle rarely gets this far)
        arm = max([px for px, _ in vertices])  # the outline's front end on its centre line [m]
        omega_max, share = float(u_max[1]), params.braking_share
        v_dot, omega_dot = params.v_dot_max, params.omega_dot_max
        v0, w0 = sit.u_prev[:2].tolist()
        a0 = float(sit.a_prev[0])
        horizon_fade = 1.0 - tau / dampers.EXIT_HORIZON
        tau = tau * dampers.EXIT_HORIZON / (dampers.EXIT_HORIZON - tau)
        if dampers.TURN_EXITS and fade_angle < 1.0 and wx != 0.0:
            # Do not drive into it: the base's centre moves away along ŵ (the obstacle's
            # motion) at up to share of its best outrun, faded in by the time left and the
            # outrun and out by the angle, its rate changed from the previous command's by at
            # most half what the jerk window allows (a braking within the limits, no jump).
            row_v = wx  # ḋ along ŵ per unit v
            pace = min(share * v_max, speed) if dampers.SLOW_EXITS else share * v_max * fade_run
            target = pace * abs(wx) * horizon_fade * (1.0 - fade_angle)
            # The next v within the jerk window: v0 + (a0 ± v̇_max·dt/jerk_time)·dt (half of it),
            # the acceleration along ŵ never beyond its limit v̇_max (already braking at it).
            swing = 0.5 * v_dot * min(dt / jerk_time, 1.0)
            along_a = min(math.copysign(a0, row_v) + swing, v_dot)
            need = min(target, row_v * v0 + dt * abs(row_v) * along_a)
            away = np.array([c * wx - s * wy, s * wx + c * wy, 0.0])  # ŵ, world
            point = np.array([x, y, 0.5 * deck])
            time = dampers.HOLD_TIME if need <= dampers.MOVABLE else 1.0 / need
            pair = _base_exit_in_floats(robot, sit, o, point, away, r_min - 1.0, r_min, r, time,
                              max(-need, 0.0))  # fmt: skip
            pair.obstacle_velocity = np.zeros(3)
            pairs.append(pair)
        if dampers.TURN_EXITS and fade_angle < 1.0 and ny != 0.0:
            # Turn first: the heading turned off the line by dampers.CROSSING_ANGLE, the way that
            # makes driving away from the obstacle (along ŵ: reversing from one head-on)
            # carry the base to the nearer side, within half the time left.
            turn = sign
            gain = abs(wx)  # d(sin of the angle)/dt per rad/s
            angle = -turn * wy * math.copysign(1.0, wx)  # grows as the base turns by `turn`
            deficit = lateral - angle
            if deficit > 0.0 and gain > 0.0:
                t_turn = max(0.5 * tau / fade_run, dt)
                need = min(
                    arm * deficit / (gain * t_turn),
                    share * arm * omega_max,
                    max(arm * turn * w0 + 0.5 * dt * arm * omega_dot, 0.0),
                )
                time = arm * deficit / gain / need if need > dampers.MOVABLE else dampers.HOLD_TIME
                # A pair on the front end of the centre line along the base's lateral axis:
                # its rate is arm·ω (v moves it along the heading), its gap the turn still to
                # make. Like every pair it feeds forward its obstacle's velocity along its
                # normal: once the base has turned, a faster obstacle asks a faster turn.
                point = np.array([x + c * arm, y + s * arm, 0.5 * deck])
                lateral_dir = np.array([-s * turn, c * turn, 0.0])
                pairs.append(
                    _base_exit_in_floats(robot, sit, o, point, lateral_dir,
                               r_min - arm * deficit / gain, r_min, r, time)
                )  # fmt: skip
        if fade <= 0.0:
            continue
        tau = tau / fade
        normal = np.array([sign * (c * nx - s * ny), sign * (s * nx + c * ny), 0.0])
        leeway_share = (1.0 - fade_angle) if dampers.TURN_EXITS else 0.0
        for (px, py), offset in zip(vertices, across, strict=True):
            clearance = sign * offset - rho
            if clearance >= r:
                continue
            time = tau
            if clearance < r_min:
                # The need at most ``share`` of the most the vertex can do along n̂ (v along
                # the heading, ω about the centre), as the braking dampers plan, and at most
                # its rate under the previous command plus half a tick's acceleration: an
                # exit asks the base to accelerate out, never for more than it can this tick.
                row_v, row_w = sign * nx, sign * (-nx * py + ny * px)  # ṡ per unit v, ω
                capacity = share * (abs(row_v) * v_max + abs(row_w) * omega_max)
                reach = 0.5 * dt * (abs(row_v) * v_dot + abs(row_w) * omega_dot)
                need = min((r_min - clearance) / tau, capacity, row_v * v0 + row_w * w0 + reach)
                # A need that vanishes holds the clearance (ṡ ≥ 0), never a least rate: two
                # vertices on one side, across the centre, then ask ω ≥ ε and ω ≤ −ε.
                time = (r_min - clearance) / need if need > dampers.MOVABLE else dampers.HOLD_TIME
            row_v, row_w = sign * nx, sign * (-nx * py + ny * px)
            leeway = leeway_share * (abs(row_v) * v_max + abs(row_w) * omega_max)
            point = np.array([x + c * px - s * py, y + s * px + c * py, 0.5 * deck])
            pairs.append(
                _base_exit_in_floats(
                    robot, sit, o, point, normal, clearance, r_min, r, time, leeway
                )
            )
    return pairs


def _lane_passed_in_floats(along: list[float], clear: list[float], rho: float, r: float) -> bool:
    """:func:`mmqp.control.dampers._lane_passed` on lists (as it was written)."""
    n = len(along)
    for i in range(n):
        a0, c0, a1, c1 = along[i], clear[i], along[(i + 1) % n], clear[(i + 1) % n]
        if c0 < r and a0 >= -rho:
            return False
        if (c0 < r) != (c1 < r) and a0 + (r - c0) / (c1 - c0) * (a1 - a0) >= -rho:
            return False
    return True


def _x_span_in_floats(edges: np.ndarray, yl: float) -> tuple[float, float] | None:
    """Where the line y = yl (base frame) enters and leaves the outline, or None."""
    xs = []
    for (ax, ay), (bx, by) in edges.tolist():
        if (ay - yl) * (by - yl) <= 0.0 and ay != by:
            xs.append(ax + (yl - ay) * (bx - ax) / (by - ay))
    if len(xs) < 2 or max(xs) - min(xs) <= 0.0:
        return None
    return min(xs), max(xs)


def _same_bits(a: object, b: object) -> bool:
    """Whether two fields hold the same values bit for bit (−0.0 and NaN included)."""
    if a is None or b is None:
        return a is b
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return x.shape == y.shape and x.tobytes() == y.tobytes()


def _same_pairs(got: list, want: list) -> bool:
    return len(got) == len(want) and all(
        _same_bits(getattr(p, f.name), getattr(w, f.name))
        for p, w in zip(got, want, strict=True)
        for f in dataclasses.fields(w)
    )


def _random_base_scene(rng: np.random.Generator, robot: Robot) -> tuple:
    """A tick's obstacles around the base, its proximity's radii and the base's motion: the
    duck-typed situation, q and parameters the base's exits read."""
    n, m = int(rng.integers(1, 6)), 4
    q = robot.home.copy()
    q[:3] = rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-4.0, 4.0)
    if rng.random() < 0.1:
        q[2] = rng.choice([0.0, -0.0, 1e-9, math.pi / 2])
    heading = np.array([math.cos(q[2]), math.sin(q[2]), 0.0])
    obstacles = np.column_stack([q[:2] + rng.uniform(-1.5, 1.5, (n, 2)), rng.uniform(-0.3, 1.2, n)])
    over = rng.random(n) < 0.3  # over the deck (exit_pairs')
    obstacles[over] = np.column_stack(
        [q[:2] + rng.uniform(-0.6, 0.6, (int(over.sum()), 2)), rng.uniform(0.3, 1.5, over.sum())]
    )
    speed = rng.choice([0.0, 0.01, 0.02, 0.05, 0.3, 1.0, 2.0], n) * rng.uniform(0.5, 1.5, n)
    direction = rng.normal(size=(n, 3))
    along = rng.random(n) < 0.2  # along the heading (ŵ_y = 0 in the base frame), or 1e-9 off
    direction[along] = heading * rng.choice([-1.0, 1.0]) + [0.0, 0.0, rng.choice([0.0, -0.3])]
    velocities = direction / np.linalg.norm(direction, axis=1)[:, None] * speed[:, None]
    velocities[rng.random(n) < 0.1, 2] = 0.0
    velocities[over, 2] = -rng.uniform(0.0, 1.0, int(over.sum()))
    r_min = rng.uniform(0.05, 0.5, (n, m))
    prox = SimpleNamespace(
        r_min=r_min, r=r_min * rng.uniform(1.05, 2.0, (n, m)), distance=np.zeros((n, m))
    )
    radius = None if rng.random() < 0.5 else rng.uniform(0.0, 0.3, n)
    sit = SimpleNamespace(
        proximity=prox,
        obstacles=obstacles,
        velocities=velocities,
        obstacle_radius=radius,
        u_prev=rng.uniform(-1.0, 1.0, robot.nu) * rng.choice([0.0, 0.1, 1.0]),
        a_prev=rng.uniform(-1.0, 1.0, robot.nu) * rng.choice([0.0, 1.0]),
    )
    params = SimpleNamespace(
        pointed=bool(rng.random() < 0.7),
        alpha_mp=math.radians(40.0),
        braking_share=float(rng.choice([0.5, 1.0])),
        v_dot_max=1.0,
        omega_dot_max=2.0,
    )
    u_max = np.r_[rng.uniform(0.5, 1.5), rng.uniform(0.5, 2.0), np.full(robot.nu - 2, 2.0)]
    return sit, q, params, u_max


def test_the_base_exit_kernels_have_the_bits_of_plain_floats(monkeypatch) -> None:
    robot = Robot.mir100_ur10()
    rng = np.random.default_rng(11)
    counts = np.zeros(3, int)
    for i in range(6_000):
        sit, q, params, u_max = _random_base_scene(rng, robot)
        xi, dt = float(rng.choice([0.2, 0.5, 2.0])), 0.002
        jerk_time = float(rng.choice([math.inf, 0.1]))
        for flag in ("TURN_EXITS", "SLOW_EXITS", "CROSSING_PASSED_IN_LANE"):
            monkeypatch.setattr(dampers, flag, bool(rng.random() < 0.8))
        got = dampers.exit_pairs(sit, q, robot, params, xi, dt)
        want = _exit_pairs_in_floats(sit, q, robot, params, xi, dt)
        assert _same_pairs(got, want), i
        counts[0] += len(want)
        args = (sit, q, robot, params, u_max, xi, dt, jerk_time)
        got = dampers.crossing_exits(*args)
        want = _crossing_exits_in_floats(*args)
        assert _same_pairs(got, want), i
        counts[1] += len(want)
        counts[2] += sum(p.obstacle_velocity is dampers._AT_REST for p in got)
    assert counts.min() > 500, counts  # (the scenes give every kind of exit, many)


def test_a_scene_without_proximity_or_obstacles_gives_no_base_exits() -> None:
    robot = Robot.mir100_ur10()
    sit, q, params, u_max = _random_base_scene(np.random.default_rng(0), robot)
    for empty in (SimpleNamespace(**{**vars(sit), "proximity": None}),):
        assert dampers.exit_pairs(empty, q, robot, params, 0.5, 0.002) == []
        assert dampers.crossing_exits(empty, q, robot, params, u_max, 0.5, 0.002) == []


def test_the_leaned_exit_normals_have_the_bits_of_the_lean_in_floats() -> None:
    """:func:`mmqp.control.dampers._exit_normals` (the best direction leaned on in the same
    compiled call) against the best direction, then the lean as it was written (its own
    kernel then): offset + SQUEEZE_LEAN·best over its norm, in Python's floats."""
    rng = np.random.default_rng(5)
    nu = 8
    for _ in range(300):
        k = int(rng.integers(1, 7))
        jac = rng.normal(size=(k, 3, nu)) * rng.choice([1e-6, 1.0])
        w = rng.normal(size=(k, 3))
        w /= np.linalg.norm(w, axis=1)[:, None]
        offset = rng.normal(size=(k, 3)) * rng.choice([0.0, 1e-3, 0.02, 0.5])
        u_max = rng.uniform(0.5, 2.0, nu)
        best = dampers._best_across(jac, w, u_max, offset)
        got = dampers._exit_normals(jac, w, u_max, offset)
        for j in range(k):
            d = [o + dampers.SQUEEZE_LEAN * b for o, b in zip(offset[j], best[j], strict=True)]
            norm = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
            assert got[j].tobytes() == np.array([x / norm for x in d]).tobytes()


def test_the_lateral_candidates_are_the_squeezes_and_paths_each_kernel_finds() -> None:
    """:func:`mmqp.control.dampers._lateral_candidates` (both searches in one call) writes
    each kernel's own rows, and for each exit, squeezes first, the (obstacle, part) of its
    point and its line's ŵ and offset, copied from those rows (bit for bit)."""
    rng = np.random.default_rng(5)
    found = np.zeros(2, int)
    for _ in range(4_000):
        n, m = int(rng.integers(1, 5)), int(rng.integers(2, 6))
        obstacles = rng.uniform(-0.6, 0.6, (n, 3))
        velocities = rng.normal(size=(n, 3)) * rng.choice([0.0, 0.01, 0.3, 1.0], (n, 1))
        r_min = rng.uniform(0.05, 0.3, (n, m))
        r = r_min * rng.uniform(1.05, 3.0, (n, m))
        distance = r_min + rng.uniform(-0.05, 1.2, (n, m))
        point = rng.uniform(-0.6, 0.6, (n, m, 3))
        normal = rng.normal(size=(n, m, 3))
        normal /= np.linalg.norm(normal, axis=2)[..., None]
        xi, dt = float(rng.choice([0.2, 0.5, 2.0])), 0.002
        squeezes, paths = bool(rng.random() < 0.8) and n >= 2, bool(rng.random() < 0.8)
        most = m + n * (m - 1)
        squeeze, path = np.empty((m, 17)), np.empty((n * (m - 1), 12))
        body = rng.integers(0, 20, m)
        which, lines = np.empty((most, 3), np.int64), np.empty((most, 9))
        k_s, k_p = dampers._lateral_candidates(
            obstacles, velocities, distance, r_min, r, normal, point, body, xi, dt,
            squeezes, paths, squeeze, path, which, lines,
        )  # fmt: skip
        want_s, want_p = np.empty((m, 17)), np.empty((n * (m - 1), 12))
        ks = 0 if not squeezes else dampers._squeeze_candidates(
            obstacles, velocities, distance, r_min, r, normal, point, dampers.SQUEEZE_REACH,
            dampers.SQUEEZE_COS, dampers.SQUEEZE_HORIZON, xi, dt, want_s,
        )  # fmt: skip
        kp = 0 if not paths else dampers._path_candidates(
            obstacles, velocities, point, r_min, r, xi, dt, dampers.CROSSING_SPEED,
            dampers.PATH_HORIZON, dampers.DAMPER_BUFFER, want_p,
        )  # fmt: skip
        assert (k_s, k_p) == (ks, kp)
        assert _same_bits(squeeze[:ks], want_s[:ks]) and _same_bits(path[:kp], want_p[:kp])
        picks = np.concatenate((want_s[:ks, [3, 0]], want_p[:kp, [0, 1]]))
        assert np.array_equal(which[: ks + kp, :2], picks.astype(np.int64))
        assert np.array_equal(which[: ks + kp, 2], body[picks[:, 1].astype(int)])
        line = np.concatenate((want_s[:ks, 8:14], want_p[:kp, 9:12], want_p[:kp, 6:9]), axis=None)
        got = np.concatenate(
            (lines[:ks, :6].ravel(), lines[ks : ks + kp, :3], lines[ks : ks + kp, 3:6]), axis=None
        )
        assert _same_bits(got, line)
        picked = point[picks[:, 0].astype(int), picks[:, 1].astype(int)]
        assert _same_bits(lines[: ks + kp, 6:], picked)
        found += (ks, kp)
    assert found.min() > 300, found  # (both kinds, many)


def test_the_base_exits_are_the_deck_exits_then_the_crossing_exits(monkeypatch) -> None:
    """:func:`mmqp.control.dampers.base_exits` (both kernels in one compiled call) gives
    :func:`~mmqp.control.dampers.exit_pairs` then, with ``crossing``,
    :func:`~mmqp.control.dampers.crossing_exits`: the same pairs, bit for bit, in order."""
    robot = Robot.mir100_ur10()
    rng = np.random.default_rng(13)
    counts = np.zeros(2, int)
    for i in range(3_000):
        sit, q, params, u_max = _random_base_scene(rng, robot)
        xi, dt = float(rng.choice([0.2, 0.5, 2.0])), 0.002
        jerk_time = float(rng.choice([math.inf, 0.1]))
        for flag in ("TURN_EXITS", "SLOW_EXITS", "CROSSING_PASSED_IN_LANE"):
            monkeypatch.setattr(dampers, flag, bool(rng.random() < 0.8))
        crossing = bool(rng.random() < 0.8)
        deck = dampers.exit_pairs(sit, q, robot, params, xi, dt)
        args = (sit, q, robot, params, u_max, xi, dt, jerk_time)
        want = deck + (dampers.crossing_exits(*args) if crossing else [])
        assert _same_pairs(dampers.base_exits(*args, crossing), want), i
        counts += (len(deck), len(want) - len(deck))
    assert counts.min() > 300, counts  # (both kinds, many)
    empty = SimpleNamespace(**{**vars(sit), "proximity": None})
    assert dampers.base_exits(empty, q, robot, params, u_max, 0.5, 0.002) == []


def test_the_shares_from_the_largest_pulls_are_the_pass_over_the_claims() -> None:
    """:func:`mmqp.control.dampers._shares` reading each joint's largest reliance either way
    (:func:`~mmqp.control.dampers._pulls`, once per tick) gives the bits of its pass over
    every claim (rows with zeros, signed zeros, ties and tiny entries among them)."""
    rng = np.random.default_rng(17)
    shortcuts = 0
    for i in range(3_000):
        n, m, nu = int(rng.integers(1, 5)), int(rng.integers(1, 10)), 8
        rows = rng.normal(size=(n, m, nu)) * rng.choice([1e-3, 0.1, 1.0], (n, m, 1))
        rows[rng.random((n, m, nu)) < 0.15] = 0.0
        rows[rng.random((n, m, nu)) < 0.05] = -0.0
        if i % 3 == 0:  # ties: one pair's row repeated
            rows[rng.integers(n), rng.integers(m)] = rows[0, 0]
        if i % 50 == 0:
            rows[0, 0, rng.integers(2, nu)] = 1e-170 * rng.choice([-1.0, 1.0])
        deceleration = np.abs(rows) @ np.full(nu, 2.0) + rng.choice([0.0, 1e-3])
        claims = rng.choice([0.0, 0.3, 1.0], (n, m)) * (deceleration > dampers.MOVABLE)
        claiming = np.argwhere(claims > 0.0)
        u_dot_max = rng.uniform(0.5, 3.0, nu)
        share = float(rng.choice([0.5, 1.0]))
        pull = np.empty((2, nu))
        exact = dampers._pulls(rows, deceleration, u_dot_max, claims, claiming, pull)
        shortcuts += exact
        if not exact:
            continue
        for o in range(n):
            for j in range(m):
                fast, slow = np.empty(nu), np.empty(nu)
                got = dampers._shares(
                    o, j, rows, deceleration, u_dot_max, share, claims, claiming, pull, True, fast
                )
                want = dampers._shares(
                    o, j, rows, deceleration, u_dot_max, share, claims, claiming, pull, False, slow
                )
                assert _same_bits(got, want) and _same_bits(fast, slow), (i, o, j)
    assert 2_000 < shortcuts < 3_000, shortcuts  # (the tiny rows take the pass)
