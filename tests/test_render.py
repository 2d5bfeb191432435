"""Offscreen rendering (EGL, headless), overlays, video files and the viewer's no-display error.

Rendering tests *fail* (never skip) when no OpenGL backend works: a silent skip would hide a
broken video pipeline.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before this module's first GL use

import dataclasses
import re
from pathlib import Path

import imageio.v2 as imageio
import mujoco
import numpy as np
import pytest
from PIL import Image

import mmqp
from mmqp.control.solution import Status
from mmqp.errors import InvalidInputError, RenderError, UnknownNameError
from mmqp.render import (
    NO_DISPLAY_MESSAGE,
    add_obstacles,
    add_repulsion_arrow,
    add_run_overlays,
    create_renderer,
    render_frames,
    render_video,
    select_backend,
    view,
    write_video,
)
from mmqp.render import backend as render_backend
from mmqp.render import video as render_video_module
from mmqp.render.caption import caption, draw_caption
from mmqp.render.video import frame_indices, resolve_camera
from mmqp.render.viewer import KEY_BACKSPACE, KEY_RIGHT, KEY_SPACE, Playback

W, H = 160, 120  # [px]


@pytest.fixture(scope="module")
def gl() -> str:
    """The working OpenGL backend; fails the test with the reason if there is none."""
    try:
        name = select_backend()
        renderer = create_renderer(mmqp.Robot.mir100_ur10().model, 16, 16)
    except RenderError as exc:
        pytest.fail(f"offscreen rendering does not work on this machine: {exc}")
    renderer.close()
    return name


@pytest.fixture(scope="module")
def ex1(robot: mmqp.Robot) -> tuple[mmqp.Result, mmqp.Scenario]:
    """Example 1 (equal weights), first 0.6 s at dt = 20 ms: the arm holds the tool."""
    scenario = dataclasses.replace(mmqp.load_scenario("example1_equal"), duration=0.6)
    scenario = scenario.with_dt(0.02)
    return mmqp.simulate(scenario, robot=robot), scenario


@pytest.fixture(scope="module")
def ex3(robot: mmqp.Robot) -> tuple[mmqp.Result, mmqp.Scenario]:
    """Example 3 at dt = 20 ms: the whole run (the base travels ~4.3 m)."""
    scenario = mmqp.load_scenario("example3_zones").with_dt(0.02)
    return mmqp.simulate(scenario, robot=robot), scenario


def first_seconds(result: mmqp.Result, seconds: float) -> mmqp.Result:
    """The run's log cut to t ≤ seconds."""
    keep = result.log["t"] <= seconds + 1e-9
    return dataclasses.replace(result, log={k: v[keep] for k, v in result.log.items()})


# ------------------------------------------------------------------------- frames
def test_frames_have_the_requested_shape_and_are_not_blank(gl, robot, ex1):
    result, scenario = ex1
    frames = list(render_frames(result, scenario, robot, 5, W, H, "fixed", progress=False))
    assert len(frames) == 4  # t = 0, 0.2, 0.4, 0.6 s
    for frame in frames:
        assert frame.shape == (H, W, 3)
        assert frame.dtype == np.uint8
        assert frame.std() > 10.0
        assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50


def test_frames_show_red_obstacle(gl, robot, ex1):
    result, scenario = ex1
    frame = next(render_frames(result, scenario, robot, 5, W, H, "fixed", progress=False))
    red = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    assert red.sum() > 20


def test_robot_moves_between_frames(gl, robot, ex3):
    result, scenario = ex3
    start_to_8s = first_seconds(result, 8.0)
    assert np.linalg.norm(start_to_8s.log["q"][-1, :2] - start_to_8s.log["q"][0, :2]) > 0.4
    for camera in ("track", "fixed"):
        first, last = render_frames(
            start_to_8s, scenario, robot, 1 / 8, W, H, camera, progress=False
        )
        changed = np.abs(first.astype(int) - last.astype(int)).max(axis=2) > 40
        assert changed.mean() > 0.01, camera  # 2–3 % here: the robot is small in the frame


def test_same_configuration_renders_the_same_frame(gl, robot, ex1):
    result, scenario = ex1
    still = first_seconds(result, 0.0)
    still = dataclasses.replace(
        still, log={k: np.concatenate([v, v]) for k, v in still.log.items()}
    )
    still.log["t"][1] = 0.1
    a, b = render_frames(
        still, scenario, robot, 10, W, H, "fixed", progress=False, overlay_text=False
    )
    np.testing.assert_array_equal(a, b)


def test_caption_gives_time_solver_zone_margin_and_status(ex3):
    result, _ = ex3
    log = dict(result.log)
    k = int(np.argmin(np.min(log["margin"], axis=1)))  # the closest tick of the run
    text = caption(log, k, result.solver, result.backend)
    margin_mm = 1e3 * float(np.min(log["margin"][k]))
    assert f"t = {log['t'][k]:6.2f} s" in text
    assert f"zone {int(log['zone'][k])}: " in text
    assert f"margin {margin_mm:+.0f} mm" in text
    assert text.endswith(Status.OK.value) and "closed_form" in text  # no backend shown
    log["status"] = np.full_like(log["status"], Status.FALLBACK_STOP.code)
    qp_text = caption(log, k, "qp", "daqp")
    assert qp_text.endswith("fallback_stop") and "qp (daqp)" in qp_text
    del log["zone"], log["status"]  # an old log without them: the rest is still written
    assert "zone" not in caption(log, k, "qp", "daqp")


def test_caption_band_is_drawn_at_the_top_only():
    grey = np.full((120, 160, 3), 128, dtype=np.uint8)
    frame = draw_caption(grey, "t = 1.00 s   qp (daqp)")
    assert frame.shape == grey.shape and frame.dtype == np.uint8
    band, rest = frame[:8], frame[40:]
    assert band.mean() < 100 and (frame[:12] > 200).all(axis=2).any()  # dark band, white text
    np.testing.assert_array_equal(rest, grey[40:])


def test_frames_carry_the_caption(gl, robot, ex1):
    result, scenario = ex1
    plain, text = (
        next(render_frames(result, scenario, robot, 5, W, H, "fixed", False, overlay_text=o))
        for o in (False, True)
    )
    # plain and text are two renders of one frame, which Mesa's threaded rasteriser has given
    # apart under load (0.4 % of the values, in one CI run): compared as mean differences.
    words = caption(result.log, 0, "closed_form", "daqp")
    band = np.any(draw_caption(np.full_like(plain, 255), words) != 255, axis=2)  # box, text
    assert band[: H // 4].all(axis=1).any() and not band[H // 2 :].any()

    def off(a, b, where):
        return np.abs(a.astype(int) - b.astype(int))[where].mean()

    expected = draw_caption(plain, words)
    other = draw_caption(plain, caption(result.log, len(result.log["t"]) - 1, "qp", "daqp"))
    assert off(text, expected, band) <= 0.5 and off(text, plain, ~band) <= 0.5
    assert off(expected, plain, band) > 20  # the caption shows
    assert off(text, other, band) > 10 * max(off(text, expected, band), 0.1)  # and says this


def test_auto_camera_tracks_only_long_base_travel(ex1, ex3):
    assert resolve_camera("auto", ex1[0].log) == "fixed"
    assert resolve_camera("auto", ex3[0].log) == "fixed"  # the whole 4.5 m transfer framed
    long = {"q": ex3[0].log["q"] * np.r_[2.0, 2.0, np.ones(7)]}  # the same run over 9 m
    assert resolve_camera("auto", long) == "track"
    assert resolve_camera("track", ex1[0].log) == "track"
    with pytest.raises(UnknownNameError, match=r"camera 'side'.*\['auto', 'fixed', 'track'\]"):
        resolve_camera("side", ex1[0].log)


def test_fixed_camera_frames_the_whole_transfer(gl, robot, ex3):
    """Every obstacle is in the first and the last frame of Example 3 (the base at both ends
    of its 4.5 m), and the base's bounding box reaches within 15 % of a frame edge."""
    result, scenario = ex3
    frames = list(render_frames(result, scenario, robot, 1 / 30, W, H, "fixed", False, False))
    for frame in (frames[0], frames[-1]):
        red = (frame[..., 0] > 150) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
        assert red[:, : W // 2].any() and red[:, W // 2 :].any()  # obstacles left and right
    moved = np.abs(frames[0].astype(int) - frames[-1].astype(int)).max(axis=2) > 40
    columns = np.flatnonzero(moved.any(axis=0))
    assert columns.min() < 0.3 * W and columns.max() > 0.7 * W  # the base crossed the frame


def test_frame_indices_sample_the_log_at_the_frame_rate():
    t = np.arange(51) * 0.02  # 0 … 1 s
    np.testing.assert_array_equal(frame_indices(t, 10), np.arange(0, 51, 5))
    np.testing.assert_array_equal(frame_indices(t, 3), [0, 17, 33, 50])
    np.testing.assert_array_equal(frame_indices(np.zeros(1), 30), [0])


# ------------------------------------------------------------------------- overlays
def test_overlays_add_geoms_to_the_scene(gl, robot, ex3):
    result, scenario = ex3
    log = result.log
    k = int(np.argmax(log["a_v"]))
    assert log["a_v"][k] > 0
    renderer = create_renderer(robot.model, W, H)
    try:
        data = mujoco.MjData(robot.model)
        data.qpos[:] = log["q"][k]
        mujoco.mj_kinematics(robot.model, data)
        renderer.update_scene(data)
        before = renderer.scene.ngeom
        added = add_run_overlays(renderer.scene, robot, scenario, log, k)
        n_obstacles, n_segments = log["obstacles"].shape[1], len(robot.segment_specs)
        # path line + target dot, wall + top edge per footprint edge, capsules, 2 per obstacle,
        # the repulsion arrow
        assert added == 2 + 2 * 5 + n_segments + 2 * n_obstacles + 1
        assert renderer.scene.ngeom == before + added
        kinds = {int(renderer.scene.geoms[i].type) for i in range(before, before + added)}
        assert int(mujoco.mjtGeom.mjGEOM_ARROW) in kinds
        assert int(mujoco.mjtGeom.mjGEOM_LINE) in kinds
    finally:
        renderer.close()


def test_overlays_stop_at_maxgeom(robot):
    scene = mujoco.MjvScene(robot.model, maxgeom=5)
    assert add_obstacles(scene, np.zeros((10, 3)), 0.1, 0.13) == 5
    assert scene.ngeom == scene.maxgeom == 5
    assert add_repulsion_arrow(scene, [0, 0, 1], [0, 0.1, 1], 0.5) == 0


def test_no_repulsion_arrow_without_activation(robot):
    scene = mujoco.MjvScene(robot.model, maxgeom=10)
    assert add_repulsion_arrow(scene, [0, 0, 1], [0, 0.1, 1], 0.0) == 0
    assert add_repulsion_arrow(scene, [0, 0, 1], [0, 0.1, 1], 0.5) == 1
    geom = scene.geoms[0]
    assert geom.type == mujoco.mjtGeom.mjGEOM_ARROW
    np.testing.assert_allclose(geom.size[2], 0.5 * 1.5, atol=1e-9)  # length a_v · scale [m]


# ------------------------------------------------------------------------- files
@pytest.fixture(scope="module")
def frames(gl, robot, ex1) -> list[np.ndarray]:
    result, scenario = ex1
    return list(render_frames(result, scenario, robot, 10, W, H, "fixed", progress=False))


def test_write_video_writes_an_mp4(frames, tmp_path):
    path = write_video(frames, tmp_path / "run.mp4", fps=10)
    assert path == tmp_path / "run.mp4"
    assert path.stat().st_size > 1000
    with imageio.get_reader(path) as reader:
        assert reader.count_frames() == len(frames)
        assert tuple(reader.get_meta_data()["size"]) == (W, H)


def test_write_video_writes_a_gif(frames, tmp_path):
    path = write_video(iter(frames), tmp_path / "run.gif", fps=10)
    assert path.stat().st_size > 1000
    with Image.open(path) as gif:
        assert gif.n_frames == len(frames)
        assert gif.size == (W, H)


def test_write_video_falls_back_to_gif_without_ffmpeg(frames, tmp_path, monkeypatch):
    monkeypatch.setattr(render_video_module, "ffmpeg_available", lambda: False)
    with pytest.warns(RuntimeWarning, match=r"imageio-ffmpeg is not installed.*run\.gif"):
        path = write_video(frames, tmp_path / "run.mp4", fps=10)
    assert path == tmp_path / "run.gif"
    assert path.stat().st_size > 1000
    assert not (tmp_path / "run.mp4").exists()


def test_render_video_end_to_end(gl, robot, ex1, tmp_path):
    result, scenario = ex1
    path = render_video(
        result, scenario, tmp_path / "sub" / "ex1.mp4", 5, W, H, progress=False, robot=robot
    )
    assert path == tmp_path / "sub" / "ex1.mp4"
    assert path.stat().st_size > 1000


# ------------------------------------------------------------------------- errors
@pytest.mark.parametrize("fps", [0, -30, float("nan"), float("inf")])
def test_bad_fps_is_rejected(robot, ex1, fps, tmp_path):
    result, scenario = ex1
    with pytest.raises(InvalidInputError, match="fps must be a finite number > 0"):
        render_frames(result, scenario, robot, fps, W, H)
    with pytest.raises(InvalidInputError, match="fps must be a finite number > 0"):
        write_video([np.zeros((H, W, 3), np.uint8)], tmp_path / "x.mp4", fps)


@pytest.mark.parametrize(
    ("width", "height", "message"),
    [
        (1281, 480, r"width = 1281 px exceeds the model's offscreen buffer \(width <= 1280 px"),
        (640, 961, r"height = 961 px exceeds the model's offscreen buffer \(height <= 960 px"),
        (0, 480, r"width must be a positive integer in \[px\], got 0"),
        (640, 48.5, r"height must be a positive integer in \[px\], got 48.5"),
    ],
)
def test_bad_size_is_rejected(robot, ex1, width, height, message):
    result, scenario = ex1
    with pytest.raises(InvalidInputError, match=message):
        render_frames(result, scenario, robot, 30, width, height)


def test_bad_video_path_and_empty_input_are_rejected(tmp_path):
    with pytest.raises(InvalidInputError, match=r"must end in one of \['.mp4'"):
        write_video([np.zeros((H, W, 3), np.uint8)], tmp_path / "run.avi")
    with pytest.raises(InvalidInputError, match="no frames to write"):
        write_video([], tmp_path / "run.gif")
    assert not (tmp_path / "run.gif").exists()


def test_log_that_does_not_fit_the_robot_is_rejected(robot, ex1):
    result, scenario = ex1
    broken = dataclasses.replace(result, log={**result.log, "q": result.log["q"][:, :5]})
    with pytest.raises(InvalidInputError, match=r"result.log\['q'\] must have shape \(n, 9\)"):
        render_frames(broken, scenario, robot)
    missing = dataclasses.replace(result, log={"t": result.log["t"]})
    with pytest.raises(InvalidInputError, match=r"result\.log lacks"):
        render_frames(missing, scenario, robot)


def test_backend_failure_names_both_backends_and_the_fix(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(render_backend, "_selected", None)
    monkeypatch.setattr(render_backend, "probe_backend", lambda name: f"{name} is broken")
    with pytest.raises(RenderError) as info:
        select_backend()
    message = str(info.value)
    for part in ("MUJOCO_GL=egl failed (egl is broken)", "MUJOCO_GL=osmesa failed", "libosmesa6"):
        assert part in message


def test_disabled_backend_is_reported(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "disable")
    with pytest.raises(RenderError, match="MUJOCO_GL=disable disables rendering"):
        select_backend()


def test_probe_finds_egl(gl):
    assert gl == "egl"
    assert render_backend.probe_backend("egl") is None
    reason = render_backend.probe_backend("no_such_backend")
    assert reason is not None and "MUJOCO_GL" in reason


# ------------------------------------------------------------------------- viewer
def test_viewer_without_display_raises_the_cli_message(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RenderError, match=re.escape(NO_DISPLAY_MESSAGE)) as info:
        view("example1_equal")
    assert str(info.value) == (
        "no display found: use `mmqp run NAME --video out.mp4` to render a video instead"
    )


def test_viewer_keys_pause_step_and_restart():
    playback = Playback(n_frames=3)
    playback.advance()
    assert playback.frame == 1
    playback.on_key(KEY_RIGHT)  # ignored while playing
    assert playback.frame == 1
    playback.on_key(KEY_SPACE)
    playback.advance()
    assert (playback.paused, playback.frame) == (True, 1)
    playback.on_key(KEY_RIGHT)
    playback.on_key(KEY_RIGHT)
    assert playback.frame == 2  # held at the last frame
    playback.on_key(KEY_BACKSPACE)
    assert playback.frame == 0
    playback.on_key(KEY_SPACE)
    assert not playback.paused


def test_render_package_exports(tmp_path: Path):
    import mmqp.render

    for name in mmqp.render.__all__:
        assert hasattr(mmqp.render, name), name
