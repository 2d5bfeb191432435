"""Scene MJCF geoms as obstacles: MuJoCo's witness points, loading rules, a shipped run, drawing."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import mmqp
from mmqp.environment.scene import Scene, convex_hull
from mmqp.environment.scene_distances import SceneDistances
from mmqp.errors import InvalidInputError, ScenarioError
from mmqp.plots.top_view import plot_top_view
from mmqp.render.surroundings import add_scene_geoms
from mmqp.scenario import load_scenario
from mmqp.simulation import simulate

SCENE = """<mujoco>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <geom name="decor" type="sphere" size="0.3" pos="0.9 0 1.0" contype="0" conaffinity="0"/>
    <geom name="board" type="box" size="0.3 0.4 0.02" pos="1.0 0.0 0.8" euler="0 0 20"/>
    <geom name="post" type="cylinder" size="0.04 0.5" pos="0.7 0.6 0.5"/>
    <geom name="rail" type="capsule" size="0.03" fromto="-0.9 -0.7 0.3 0.9 -0.7 0.9"/>
    <geom name="ball" type="sphere" size="0.1" pos="0.3 0.3 1.4"/>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "scene.xml"
    path.write_text(SCENE)
    return path


def _geom_distance_by_sampling(scene: Scene, g: int, segment: np.ndarray) -> float:
    """Distance from a segment to one geom: the least of MuJoCo's point (tiny sphere) distances
    along the segment, sampled every 0.5 mm (an upper bound, tight to the sampling)."""
    spec = mujoco.MjSpec.from_file(str(scene.path))
    probe = spec.worldbody.add_body(name="probe", mocap=True)
    probe.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-6, 0, 0], contype=0, conaffinity=0)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    probe_id = model.ngeom - 1
    length = float(np.linalg.norm(segment[1] - segment[0]))
    best = np.inf
    for s in np.linspace(0.0, 1.0, max(2, int(length / 5e-4))):
        data.geom_xpos[probe_id] = segment[0] + s * (segment[1] - segment[0])
        best = min(best, mujoco.mj_geomDistance(model, data, probe_id, g, 10.0, None))
    return best


def test_floor_and_visual_geoms_are_not_obstacles(scene_file):
    scene = Scene(scene_file)
    assert scene.names == ["board", "post", "rail", "ball"]


def test_witnesses_are_each_parts_nearest_surface_point(robot, scene_file):
    """For every (segment, geom) pair within the cut-off, the segment's distance to its witness
    is its distance to the geom (within the sampling), and the witness lies on the geom."""
    scene = Scene(scene_file)
    distances = SceneDistances(scene, robot, mmqp.Params())
    q = robot.home.copy()
    q[3:] += np.array([0.3, -0.2, 0.4, 0.1, -0.3, 0.2])
    robot.update(q)
    found = distances.witnesses(q, 0.5)
    segments = robot.segments(q)
    n_seg, n_geom = len(segments), len(scene)
    checked = 0
    for point, key in zip(found.xyz, found.keys.tolist(), strict=True):
        part, g = divmod(key, n_geom)
        if part >= n_seg:
            continue
        seg = segments[part]
        seg_d = mmqp.geometry.point_segment_distances(point[None], seg[None]).distance[0, 0]
        sampled = _geom_distance_by_sampling(scene, int(scene.geom_ids[g]), seg)
        assert seg_d == pytest.approx(sampled, abs=1e-3)
        checked += 1
    assert checked >= 3
    assert len(found.keys) == len(set(found.keys.tolist()))


def test_no_witness_beyond_the_cut_off(robot, scene_file):
    distances = SceneDistances(Scene(scene_file), robot, mmqp.Params())
    q = robot.home.copy()
    q[0] = -5.0  # the robot 5 m away from every geom
    assert distances.witnesses(robot.update(q), 0.5).xyz.shape == (0, 3)


@pytest.mark.parametrize(
    "body, match",
    [
        ('<body name="door"><joint type="hinge"/><geom type="box" size="1 1 1"/></body>', "door"),
        ('<body name="cart" mocap="true"><geom type="box" size="1 1 1"/></body>', "cart"),
    ],
)
def test_a_scene_body_that_can_move_is_refused(tmp_path, body, match):
    path = tmp_path / "moving.xml"
    path.write_text(f"<mujoco><worldbody>{body}</worldbody></mujoco>")
    with pytest.raises(InvalidInputError, match=match):
        Scene(path)


def test_missing_scene_file_refused(tmp_path):
    with pytest.raises(InvalidInputError, match="does not exist"):
        Scene(tmp_path / "none.xml")


def test_scenario_environment_relative_to_the_toml(tmp_path, scene_file):
    (tmp_path / "here.xml").write_text(SCENE)
    toml = """duration = 1.0
[environment]
mjcf = "{name}"
[start]
position = [0.5, 0.0, 1.1]
[target]
position = [0.5, 0.0, 1.1]
"""
    (tmp_path / "ok.toml").write_text(toml.format(name="here.xml"))
    assert load_scenario(tmp_path / "ok.toml").environment == tmp_path / "here.xml"
    (tmp_path / "bad.toml").write_text(toml.format(name="missing.xml"))
    with pytest.raises(ScenarioError, match=r"missing\.xml"):
        load_scenario(tmp_path / "bad.toml")
    (tmp_path / "key.toml").write_text(toml.format(name="here.xml") + "[environment.x]\n")
    with pytest.raises(ScenarioError, match=r"\[environment\]"):
        load_scenario(tmp_path / "key.toml")


@pytest.mark.parametrize(
    "name, columns", [("table_reach", 1), ("doorway", 1), ("shelf_pick", 2), ("person_cloud", 1)]
)
def test_shipped_geometry_scenarios_in_qp_never_enter_r_min(name, columns):
    """Each shipped scenario with a scene, a sphere or a cloud, at 10 ms: the qp mode keeps
    every pair (the scene's and the cloud's points included) out of its r_min and reaches."""
    result = simulate(load_scenario(name).with_dt(0.01), solver="qp")
    assert result.ok, result.failures
    assert result.metrics["min_margin_to_r_min"] >= 0.0
    assert result.metrics["stop_ticks"] == 0
    assert result.log["margin"].shape[1] == columns  # the obstacles', then the surroundings'


def test_the_closed_form_drives_the_base_into_the_table():
    """Where the paper's law has no term for the base's height, it drives the base under the
    table's top: the qp mode's dampers (above) do not."""
    result = simulate(load_scenario("table_reach").with_dt(0.01), solver="closed_form")
    assert result.metrics["min_margin_to_r_min"] < -0.02


def test_scene_geoms_drawn_and_outlined(scene_file):
    scene = Scene(scene_file)
    vis = mujoco.MjvScene(scene.model, maxgeom=100)
    assert add_scene_geoms(vis, scene) == len(scene)
    outlines = scene.outlines_xy()
    assert len(outlines) == 4  # no plane among them
    log = simulate(load_scenario("head_on_arm").with_dt(0.05)).log
    fig = plot_top_view(log, scene_outlines=outlines, pointed=False)
    assert any(p.get_label() == "scene geometry" for p in fig.axes[0].patches)
    footprint = next(p for p in fig.axes[0].patches if p.get_label().startswith("base footprint"))
    assert len(footprint.get_xy()) == 5  # the rectangle, closed (not the pointed outline)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_convex_hull_of_a_square_and_its_centre():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]])
    np.testing.assert_allclose(convex_hull(square), [[0, 0], [1, 0], [1, 1], [0, 1]])
