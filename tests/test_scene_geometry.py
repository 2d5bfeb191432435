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
    found, _ = distances.witnesses(q, 0.5)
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


def test_the_probes_sit_on_the_robots_parts(robot, scene_file):
    """The compiled placement puts each probe where its part is: the segments' capsules on
    their axes, the base prism's mesh at the base pose, the end effector's at the tool."""
    distances = SceneDistances(Scene(scene_file), robot, mmqp.Params())
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = robot.home.copy()
        q[:3] = rng.uniform([-2.0, -2.0, -np.pi], [2.0, 2.0, np.pi])
        q[3:] += rng.uniform(-1.0, 1.0, robot.n_arm)
        distances._place(robot.update(q))
        segments = robot.segments(q)
        first, n_seg = distances._probes[0], len(segments)
        xpos, xmat = distances.data.geom_xpos, distances.data.geom_xmat.reshape(-1, 3, 3)
        for j, (a, b) in enumerate(segments):
            g = first + j
            np.testing.assert_allclose(xpos[g], (a + b) / 2, atol=1e-12)
            axis = xmat[g][:, 2] * distances.model.geom_size[g, 1]  # z axis × half length
            np.testing.assert_allclose(xpos[g] + axis, b, atol=1e-12)
        c, s = np.cos(q[2]), np.sin(q[2])
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        base = first + n_seg
        np.testing.assert_allclose(
            xpos[base], rot @ distances._mesh_pos + [q[0], q[1], 0.0], atol=1e-12
        )
        np.testing.assert_allclose(xmat[base], rot @ distances._mesh_mat, atol=1e-12)
        corners = distances._vertices[n_seg, : len(distances._base_vertices)]
        np.testing.assert_allclose(
            corners, distances._base_vertices @ rot.T + [q[0], q[1], 0.0], atol=1e-12
        )
        np.testing.assert_allclose(xpos[base + 1], robot.ee_pose(q)[:3, 3], atol=1e-12)


def test_no_witness_beyond_the_cut_off(robot, scene_file):
    distances = SceneDistances(Scene(scene_file), robot, mmqp.Params())
    q = robot.home.copy()
    q[0] = -5.0  # the robot 5 m away from every geom
    assert distances.witnesses(robot.update(q), 0.5)[0].xyz.shape == (0, 3)


def test_a_scene_body_with_a_joint_is_refused(tmp_path):
    path = tmp_path / "door.xml"
    body = '<body name="door"><joint type="hinge"/><geom type="box" size="1 1 1"/></body>'
    path.write_text(f"<mujoco><worldbody>{body}</worldbody></mujoco>")
    with pytest.raises(InvalidInputError, match="'door' has a joint"):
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


# ------------------------------------------------------------------------------ mocap bodies
MOVING = """<mujoco><worldbody>
  <body name="cart" mocap="true" pos="{x} 0.3 0.9">
    <geom name="crate" type="box" size="0.15 0.15 0.15"/>
    <body name="lid" pos="0 0 0.2"><geom name="lid" type="box" size="0.15 0.15 0.02"/></body>
  </body>
  <geom name="post" type="cylinder" size="0.04 0.5" pos="0.7 -0.6 0.5"/>
</worldbody></mujoco>
"""


def test_a_moved_mocap_body_is_the_static_scene_at_its_new_place(robot, tmp_path):
    """Moving the cart (and its child) 0.4 m gives the witnesses of a file with it there."""
    moving, static = tmp_path / "moving.xml", tmp_path / "static.xml"
    moving.write_text(MOVING.format(x=1.5))
    static.write_text(MOVING.format(x=1.1).replace(' mocap="true"', ""))
    scene = Scene(moving)
    assert scene.movers == ["cart"]
    scene.move("cart", np.array([1.1, 0.3, 0.9]), np.array([-0.4, 0.0, 0.0]))
    q = robot.update(robot.home)
    found, velocity = SceneDistances(scene, robot, mmqp.Params()).witnesses(q, 0.5)
    expected, at_rest = SceneDistances(Scene(static), robot, mmqp.Params()).witnesses(q, 0.5)
    assert len(found.keys) >= 2
    np.testing.assert_array_equal(found.keys, expected.keys)
    np.testing.assert_allclose(found.xyz, expected.xyz, atol=1e-9)
    np.testing.assert_array_equal(scene.velocity[scene.moving_geoms], [[-0.4, 0.0, 0.0]] * 2)
    np.testing.assert_array_equal(velocity, scene.velocity[found.keys % len(scene)])
    np.testing.assert_array_equal(at_rest, np.zeros_like(found.xyz))


def test_witnesses_on_a_moving_body_carry_its_velocity(robot, tmp_path):
    from mmqp.environment import Surroundings

    path = tmp_path / "moving.xml"
    path.write_text(MOVING.format(x=1.1))
    scene = Scene(path)
    scene.move("cart", np.array([1.0, 0.3, 0.9]), np.array([-0.4, 0.0, 0.0]))
    surroundings = Surroundings(robot, mmqp.Params(), scene)
    q = robot.update(robot.home)
    none = np.zeros((0, 3))
    tick = surroundings.reduce(q, none, none, None, None, None)
    post = scene.names.index("post")
    on_post = (tick.keys - (1 << 41)) % len(scene) == post
    np.testing.assert_array_equal(tick.velocity[~on_post], [[-0.4, 0.0, 0.0]] * (~on_post).sum())
    np.testing.assert_array_equal(tick.velocity[on_post], 0.0)


def test_moving_an_unknown_body_is_refused(tmp_path):
    path = tmp_path / "moving.xml"
    path.write_text(MOVING.format(x=1.1))
    with pytest.raises(mmqp.UnknownNameError, match="cart"):
        Scene(path).move("trolley", np.zeros(3))


def test_scenario_bodies_move_the_scene(tmp_path):
    (tmp_path / "moving.xml").write_text(MOVING.format(x=1.6))
    (tmp_path / "cart.toml").write_text(
        """duration = 2.0
dt = 0.01
[environment]
mjcf = "moving.xml"
[[environment.bodies]]
body = "cart"
start = [1.6, 0.3, 0.9]
end = [0.95, 0.3, 0.9]
[start]
position = [0.5, 0.0, 1.1]
[target]
position = [0.5, 0.0, 1.1]
"""
    )
    scenario = load_scenario(tmp_path / "cart.toml")
    assert [b.name for b in scenario.scene_bodies] == ["cart"]
    result = simulate(scenario, solver="qp")
    assert result.metrics["min_margin_to_r_min"] >= 0.0
    # The cart came 0.65 m closer, its face 0.3 m from the tool: the least margin fell.
    margin = result.log["margin"][:, -1]
    assert margin[-1] < margin[0] - 0.05


def test_the_video_draws_a_moving_body_where_it_is(tmp_path):
    from mmqp.render.surroundings import add_surroundings

    (tmp_path / "moving.xml").write_text(MOVING.format(x=1.6))
    toml = tmp_path / "cart.toml"
    toml.write_text(
        "duration = 2.0\n[environment]\nmjcf = 'moving.xml'\n[[environment.bodies]]\n"
        "body = 'cart'\nstart = [1.6, 0.3, 0.9]\nend = [1.0, 0.3, 0.9]\n"
        "[start]\nposition = [0.5, 0.0, 1.1]\n[target]\nposition = [0.5, 0.0, 1.1]\n"
    )
    scenario = load_scenario(toml)
    scene = Scene(tmp_path / "moving.xml")
    vis = mujoco.MjvScene(scene.model, maxgeom=10)
    assert add_surroundings(vis, scenario, 2.0) == 3
    crate = next(g for g in (vis.geoms[i] for i in range(3)) if abs(g.size[2] - 0.15) < 1e-6)
    np.testing.assert_allclose(crate.pos, [1.0, 0.3, 0.9], atol=1e-6)
