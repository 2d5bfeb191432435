"""The qp mode's repulsion in one compiled pass gives the bits of its Python form."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

import mmqp.control.solvers.qp as qp
from mmqp.control.proximity import pairs_where
from mmqp.geometry.gains import Radii, gain_end_effector, gain_repulsion


def _python_repulsion(sit, v_rep):
    """The Python the pass replaced: ee_gains, repulsion_pairs, ee_repulsion and yaw_rest."""
    gains = {}
    for o, d in enumerate(sit.ee_distance.tolist()):
        _, r_m, r = sit.ee_radii[o].tolist()
        if d < r:
            gains[o] = gain_end_effector(d, Radii(0.0, r_m, r))
    pairs = []
    prox = sit.proximity
    if prox is not None:
        m = prox.distance.shape[1]
        for o, part in pairs_where(prox.distance < prox.r):
            d = prox.distance.item(o, part)
            radii = Radii(prox.r_min.item(o, part), prox.r_m.item(o, part), prox.r.item(o, part))
            a_h = (1.0 - gains.get(o, 0.0)) * gain_end_effector(d, radii)
            if a_h > 0.0:
                pairs.append((o * m + part, gain_repulsion(d, radii), a_h))
    x = y = z = 0.0
    for o, a_e in gains.items():
        k = a_e * v_rep
        nx, ny, nz = sit.ee_normal[o].tolist()
        x, y, z = x + k * nx, y + k * ny, z + k * nz
    norm = math.sqrt(x * x + y * y + z * z)
    if norm > v_rep:
        scale = v_rep / norm
        x, y, z = x * scale, y * scale, z * scale
    v = sit.xdot_d[:3]
    rest = qp.YAW_REST_SPEED**2 / (qp.YAW_REST_SPEED**2 + float(v @ v))
    clear = 1.0
    if pairs or gains:
        clear -= max([pair[2] for pair in pairs] + list(gains.values()))
    if len(sit.ee_distance):
        clear *= qp._least_clear_step(
            sit.obstacle_distance,
            sit.obstacle_r_min,
            sit.ee_distance,
            sit.ee_radii,
            sit.velocities,
            qp.YAW_CLEAR_BY_SPEED,
        )
    return pairs, (x, y, z), rest * clear


def _random_situation(rng, n, m):
    """Pairs and end-effector distances around their radii, some exactly on r_m and r."""
    r_min = rng.uniform(0.1, 0.4, (n, m))
    r = 4.0 / 3.0 * r_min
    r_m = 0.5 * (r_min + r)
    distance = r_min + rng.uniform(-0.2, 1.2, (n, m)) * (r - r_min)
    ee_radii = np.stack([r_min[:, 0], r_m[:, 0], r[:, 0]], axis=1) if n else np.zeros((0, 3))
    ee_distance = ee_radii[:, 0] + rng.uniform(-0.2, 1.5, n) * (ee_radii[:, 2] - ee_radii[:, 0])
    if n:  # edge values
        distance.flat[rng.integers(0, n * m)] = r.flat[0]
        distance.flat[rng.integers(0, n * m)] = r_m.flat[0]
        ee_distance[rng.integers(0, n)] = ee_radii[0, rng.integers(1, 3)]
    normal = rng.normal(size=(n, 3))
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    xdot_d = np.zeros(6) if rng.random() < 0.2 else rng.normal(scale=0.05, size=6)
    return SimpleNamespace(
        proximity=SimpleNamespace(distance=distance, r_min=r_min, r_m=r_m, r=r) if n else None,
        ee_distance=ee_distance,
        ee_radii=ee_radii,
        ee_normal=normal,
        obstacle_distance=distance.min(axis=1) if n else np.zeros(0),
        obstacle_r_min=r_min.min(axis=1) if n else np.zeros(0),
        velocities=rng.normal(scale=0.1, size=(n, 3)),
        xdot_d=xdot_d,
    )


@pytest.mark.parametrize("by_speed", [True, False])
def test_the_repulsion_pass_is_its_python_form_bit_for_bit(monkeypatch, by_speed):
    monkeypatch.setattr(qp, "YAW_CLEAR_BY_SPEED", by_speed)
    rng = np.random.default_rng(7)
    for trial in range(3000):
        n, m = int(rng.integers(0, 4)), int(rng.integers(1, 9))
        sit = _random_situation(rng, n, m)
        v_rep = float(rng.uniform(0.05, 0.5))
        got = qp.repulsion(sit, v_rep)
        pairs, ee, rest = _python_repulsion(sit, v_rep)
        assert got.pairs.tolist() == [p[0] for p in pairs], trial
        assert got.gains.tolist() == [[a_v, a_h] for _, a_v, a_h in pairs], trial
        assert got.gains.shape == (len(pairs), 2)
        assert np.array(got.ee).tobytes() == np.array(ee).tobytes(), trial
        assert np.float64(got.yaw_rest).tobytes() == np.float64(rest).tobytes(), trial
