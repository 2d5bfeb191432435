"""Every plot function runs on a real log and draws what it should (Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Circle

import mmqp
from mmqp import plots


@pytest.fixture(scope="module")
def run():
    scenario = mmqp.load_scenario("example1_equal").with_dt(0.02)
    return scenario, mmqp.simulate(scenario)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_distance_plot_has_the_three_radii(run):
    _, result = run
    log = result.log
    fig = plots.plot_distance(log)
    ax = fig.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels[0] == "min distance d"
    for label, key in zip(labels[1:], ("r", "r_m", "r_min"), strict=True):
        low, high = float(np.min(log[key])), float(np.max(log[key]))
        assert label.startswith(f"{key} = {low:.3f}"), label  # the value is in the legend
        assert f"{high:.3f} m" in label, label
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), log["min_distance"])
    assert ax.get_ylim()[1] >= float(np.max(log["min_distance"]))  # the whole curve
    legend = ax.get_legend()
    assert legend.get_bbox_to_anchor().x0 > ax.get_window_extent().x1 - 1  # right of the data


def test_distance_plot_shades_stops(run):
    _, result = run
    log = dict(result.log)
    log["status"] = log["status"].copy()
    log["status"][10:20] = 2  # the stop code
    fig = plots.plot_distance(log)
    assert any(c.get_label() == "stop" for c in fig.axes[0].collections)


def test_velocity_plots(run):
    scenario, result = run
    p = scenario.params
    fig = plots.plot_velocities(result.log, p)
    v_ax, w_ax, arm, vd_ax, wd_ax, armd = fig.axes
    assert wd_ax.get_ylabel() == "ω̇ [rad/s²]"
    for ax in fig.axes:  # one unit per axis, in its label
        assert ax.get_ylabel().count("[") == 1, ax.get_ylabel()
    assert v_ax.get_ylabel() == "v [m/s]" and w_ax.get_ylabel() == "ω [rad/s]"
    assert len([ln for ln in arm.get_lines() if ln.get_label().startswith("q̇")]) == 6
    legend = {t.get_text() for ax in fig.axes for t in ax.get_legend().get_texts()}
    assert f"±v_max = {p.v_max:.3g} m/s" in legend
    assert "±q̈_max = 10 rad/s²" in legend  # the default joint-acceleration limit
    u, t = result.log["u"], result.log["t"]
    np.testing.assert_allclose(vd_ax.get_lines()[0].get_ydata(), np.diff(u[:, 0]) / np.diff(t))
    np.testing.assert_allclose(armd.get_lines()[2].get_ydata(), np.diff(u[:, 4]) / np.diff(t))
    fig = plots.plot_ee_velocity(result.log)
    assert len(fig.axes[0].get_lines()) == 6


def test_command_accelerations_of_a_known_ramp():
    from mmqp.plots.velocities import command_accelerations

    t = np.arange(5) * 0.1
    u = np.outer(t, [2.0, -1.0, 0.5])  # constant accelerations 2, -1, 0.5
    t_mid, acc = command_accelerations({"t": t, "u": u})
    np.testing.assert_allclose(t_mid, t[:-1] + 0.05)
    np.testing.assert_allclose(acc, np.tile([2.0, -1.0, 0.5], (4, 1)))


def test_gains_and_top_view(run):
    scenario, result = run
    fig = plots.plot_gains(result.log)
    assert {ln.get_label() for ln in fig.axes[0].get_lines()} == {"a_v", "a_h", "a_e"}
    fig = plots.plot_top_view(result.log, target_xy=scenario.ee_target[:2], zone_radii=(3.0, 1.5))
    ax = fig.axes[0]
    assert len(ax.patches) > 2  # footprints, obstacle and zone circles
    assert "end effector" in [ln.get_label() for ln in ax.get_lines()]
    legend = {t.get_text() for t in ax.get_legend().get_texts()}
    assert {
        "zone boundaries d_t = 3, 1.5 m",
        "obstacle tracks",
        "base footprint every 2 s",
    } <= legend
    obstacles = result.log["obstacles"]
    moving = [j for j in range(obstacles.shape[1]) if np.ptp(obstacles[:, j], axis=0).max() > 1e-6]
    assert moving  # Example 1's obstacle approaches the tool
    arrows = [a for a in ax.texts if getattr(a, "arrow_patch", None) is not None]
    assert len(arrows) == len(moving)  # one direction arrow per moving obstacle
    for arrow, j in zip(arrows, moving, strict=True):
        np.testing.assert_allclose(arrow.xy, obstacles[-1, j, :2])  # pointing at where it ends
    discs = [p for p in ax.patches if isinstance(p, Circle) and p.get_fill()]
    radii = np.max(result.log["obstacle_r_min"], axis=0)
    np.testing.assert_allclose(sorted(d.get_radius() for d in discs), sorted(radii))


def test_comparison_keeps_every_run_visible(run):
    _, result = run
    fig = plots.plot_comparison([result, result, result])  # three identical runs
    assert len(fig.axes) == 4
    n_obstacles = result.log["obstacles"].shape[1]
    path = fig.axes[0]
    tracks = [ln for ln in path.get_lines() if ln.get_color() == "tab:red"]
    assert len(tracks) == 2 * n_obstacles  # each obstacle's track and its end
    for ax in fig.axes:
        runs = [ln for ln in ax.get_lines() if ln.get_color() != "tab:red"]
        assert len(runs) == 3
        assert len({ln.get_color() for ln in runs}) == 3
        widths, orders = [ln.get_linewidth() for ln in runs], [ln.get_zorder() for ln in runs]
        assert widths == sorted(widths, reverse=True) and len(set(widths)) == 3  # widest lowest
        assert orders == sorted(orders) and len(set(orders)) == 3


def test_save_figures_writes_pngs(run, tmp_path):
    scenario, result = run
    paths = plots.save_figures(result, tmp_path, scenario)
    assert [p.name for p in paths] == [
        "distance.png",
        "velocities.png",
        "ee_velocity.png",
        "gains.png",
        "top_view.png",
    ]
    assert all(p.stat().st_size > 10_000 for p in paths)
