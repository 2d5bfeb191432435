"""Offscreen video of a run: sample the log at the frame rate, render with overlays, write mp4 or gif."""

from __future__ import annotations

import importlib.util
import warnings
from collections.abc import Callable, Iterable, Iterator
from copy import deepcopy
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from tqdm import tqdm

from ..errors import InvalidInputError, RenderError, check_positive, unknown_name
from ..robot import Robot
from ..scenario import Scenario
from ..simulation import Result
from .backend import create_renderer, select_backend
from .caption import caption, draw_caption
from .overlays import add_run_overlays
from .surroundings import add_surroundings

CAMERAS = ("auto", "fixed", "track")
VIDEO_SUFFIXES = (".mp4", ".mov", ".mkv", ".gif")
#: Base travel in [m] above which ``camera="auto"`` tracks the base instead of framing the
#: whole transfer (Example 3's 4.5 m still fits: the robot is ~1/6 of a 480 px frame's height).
TRACK_TRAVEL = 6.0
#: Log keys the renderer reads.
LOG_KEYS = ("t", "q", "obstacles", "r_min", "r", "p_r", "a_v")  # the caption's keys are optional
_AZIMUTH, _ELEVATION = 135.0, -25.0  # [deg]: from ahead-right of the start heading, looking down
_TRACK_DISTANCE = 4.2  # [m]


def render_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` tuned for videos: brighter headlight, no multisampling.

    The MJCF's own lighting renders a dim grey scene. Multisampling (MuJoCo's default 4×)
    with the translucent overlays costs 2–3× the frame time on software Mesa (measured 60 vs
    24 ms at 640×480) for slightly smoother edges.
    """
    copy = deepcopy(model)
    copy.vis.headlight.ambient[:] = 0.4
    copy.vis.headlight.diffuse[:] = 0.6
    copy.vis.quality.offsamples = 0
    return copy


def frame_indices(t: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the log ticks nearest the frame times 0, 1/fps, … up to the last tick.

    Args:
        t: (n,) increasing tick times in [s].
        fps: Frame rate in [frames/s].
    """
    t = np.asarray(t, dtype=float)
    times = np.arange(t[0], t[-1] + 1e-9, 1.0 / fps)
    if len(t) == 1:
        return np.zeros(len(times), dtype=int)
    right = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    left = right - 1
    return np.where(times - t[left] <= t[right] - times, left, right)


def resolve_camera(camera: str, log: dict[str, np.ndarray]) -> str:
    """``"fixed"`` or ``"track"``; ``"auto"`` tracks if the base travels > TRACK_TRAVEL.

    Args:
        camera: ``"auto"``, ``"fixed"`` or ``"track"``.
        log: The run's log.
    """
    if camera not in CAMERAS:
        raise unknown_name("camera", camera, CAMERAS)
    if camera != "auto":
        return camera
    xy = np.asarray(log["q"])[:, :2]
    travel = float(np.max(np.linalg.norm(xy - xy[0], axis=1)))
    return "track" if travel > TRACK_TRAVEL else "fixed"


def fixed_camera(
    model: mujoco.MjModel, robot: Robot, log: dict[str, np.ndarray], aspect: float = 4 / 3
) -> mujoco.MjvCamera:
    """A free camera framing the base, the tool and the obstacles over the whole run.

    The camera looks at the centre of their bounding box from the fixed azimuth and
    elevation, just far enough that all eight corners of the box fall inside the frame of
    width/height ``aspect`` (with a 5 % margin).
    """
    q = np.asarray(log["q"])
    half = 0.5 * np.hypot(robot.base.length, robot.base.width)
    points = [
        np.column_stack([q[:, :2] - half, np.zeros(len(q))]),
        np.column_stack([q[:, :2] + half, np.full(len(q), 1.3)]),
        np.asarray(log["obstacles"], dtype=float).reshape(-1, 3),
    ]
    if "ee_pose" in log:
        points.append(np.asarray(log["ee_pose"])[:, :3])
    cloud = np.vstack(points)
    low, high = cloud.min(axis=0), cloud.max(axis=0)
    centre = 0.5 * (low + high)
    corners = (
        np.array(
            [
                [x, y, z]
                for x in (low[0], high[0])
                for y in (low[1], high[1])
                for z in (low[2], high[2])
            ]
        )
        - centre
    )
    az, el = np.radians(_AZIMUTH), np.radians(_ELEVATION)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
    right = np.cross(forward, up)
    tan_v = np.tan(np.radians(0.5 * model.vis.global_.fovy))
    depth = corners @ forward  # a corner at distance + depth in front of the camera
    need = (
        np.maximum(np.abs(corners @ right) / (tan_v * aspect), np.abs(corners @ up) / tan_v) - depth
    )
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = centre
    camera.distance = 1.05 * float(np.max(need))
    camera.azimuth, camera.elevation = _AZIMUTH, _ELEVATION
    return camera


def track_camera(camera: mujoco.MjvCamera, q: np.ndarray) -> mujoco.MjvCamera:
    """Point ``camera`` at the base of configuration ``q`` from a fixed distance and angle."""
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = (q[0], q[1], 0.7)
    camera.distance = _TRACK_DISTANCE
    camera.azimuth, camera.elevation = _AZIMUTH, _ELEVATION
    return camera


def check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    """Raise unless 1 ≤ width ≤ offwidth and 1 ≤ height ≤ offheight of the model, in [px]."""
    limits = {"width": model.vis.global_.offwidth, "height": model.vis.global_.offheight}
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise InvalidInputError(f"{name} must be a positive integer in [px], got {value!r}")
        if value > limits[name]:
            raise InvalidInputError(
                f"{name} = {value} px exceeds the model's offscreen buffer ({name} <= "
                f"{limits[name]} px, <visual><global off{name}=.../> in the MJCF); choose a "
                f"smaller {name} or enlarge the buffer"
            )


def _check_log(result: Result, robot: Robot) -> dict[str, np.ndarray]:
    log = result.log
    missing = [k for k in LOG_KEYS if k not in log]
    if missing:
        raise InvalidInputError(f"result.log lacks {missing}; expected the keys {list(LOG_KEYS)}")
    q = np.asarray(log["q"])
    if q.ndim != 2 or q.shape[1] != robot.nq or len(q) == 0:
        raise InvalidInputError(
            f"result.log['q'] must have shape (n, {robot.nq}) for this robot, got {q.shape}"
        )
    return log


def render_frames(
    result: Result,
    scenario: Scenario,
    robot: Robot | None = None,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    camera: str = "auto",
    progress: bool = True,
    overlay_text: bool = True,
) -> Iterator[np.ndarray]:
    """RGB frames of a run, one per 1/fps of simulated time, with the overlays.

    Inputs are checked and the OpenGL backend is chosen when this is called; frames are
    rendered lazily as the iterator is consumed.

    Args:
        result: The run, from :func:`mmqp.simulate`.
        scenario: The scenario that was run.
        robot: The simulated robot; the paper's MiR100 + UR10 if omitted.
        fps: Frame rate in [frames/s] (of simulated time).
        width: Frame width in [px], at most the model's offwidth.
        height: Frame height in [px], at most the model's offheight.
        camera: ``"fixed"`` (frames the whole motion), ``"track"`` (follows the base) or
            ``"auto"`` (tracks when the base travels more than 1.5 m).
        progress: Show a progress bar over the frames.
        overlay_text: Write t, the zone, the solver, the minimum margin to r_min and the
            tick's status on a band at the top of each frame.

    Yields:
        (height, width, 3) ``uint8`` RGB images.

    Raises:
        InvalidInputError: for fps ≤ 0, a size outside [1, offwidth] × [1, offheight] or a log
            that does not fit the robot.
        UnknownNameError: for an unknown camera.
        RenderError: if no OpenGL backend works.
    """
    fps = check_positive(fps, "fps", " frames/s")
    robot = Robot.mir100_ur10() if robot is None else robot
    check_size(robot.model, width, height)
    log = _check_log(result, robot)
    mode = resolve_camera(camera, log)
    indices = frame_indices(np.asarray(log["t"], dtype=float), fps)
    select_backend()
    text = (lambda k: caption(log, k, result.solver, result.backend)) if overlay_text else None
    return _frames(robot, scenario, log, indices, mode, (width, height), progress, text)


def _frames(
    robot: Robot,
    scenario: Scenario,
    log: dict[str, np.ndarray],
    indices: np.ndarray,
    mode: str,
    size: tuple[int, int],
    progress: bool,
    text: Callable[[int], str] | None,
) -> Iterator[np.ndarray]:
    model = render_model(robot.model)
    renderer = create_renderer(model, *size)
    data = mujoco.MjData(model)
    option = mujoco.MjvOption()
    option.sitegroup[:] = 0
    view = fixed_camera(model, robot, log, size[0] / size[1])
    try:
        for k in tqdm(indices, disable=not progress, desc="render", unit="frame"):
            q = log["q"][k]
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            if mode == "track":
                track_camera(view, q)
            renderer.update_scene(data, camera=view, scene_option=option)
            add_run_overlays(renderer.scene, robot, scenario, log, int(k))
            add_surroundings(renderer.scene, scenario, float(log["t"][k]))
            image = renderer.render()
            yield image if text is None else draw_caption(image, text(int(k)))
    finally:
        renderer.close()


def _imageio() -> Any:
    try:
        import imageio.v2 as imageio
    except ImportError as exc:
        raise RenderError(
            "writing videos needs imageio, which mmqp installs: reinstall mmqp, or pip install "
            "'imageio[ffmpeg]'"
        ) from exc
    return imageio


def ffmpeg_available() -> bool:
    """Whether imageio-ffmpeg and its ffmpeg binary are installed."""
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        return False
    import imageio_ffmpeg

    try:
        imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return False
    return True


def check_video_requirements() -> str:
    """Check, before a long simulation, that a video can be written here.

    Returns:
        The OpenGL backend in use (``MUJOCO_GL``).

    Raises:
        RenderError: if imageio is missing or no OpenGL backend works (the message says how
            to install or configure it).
    """
    _imageio()
    return select_backend()


def check_video_path(path: str | Path) -> Path:
    """``path`` as a Path if it ends in a supported suffix (.mp4, .mov, .mkv, .gif)."""
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise InvalidInputError(
            f"video path '{path}' must end in one of {list(VIDEO_SUFFIXES)}, got '{path.suffix}'"
        )
    return path


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 30) -> Path:
    """Write RGB frames to an mp4 (imageio-ffmpeg, H.264) or, for ``.gif``, a looping gif.

    Without imageio-ffmpeg a gif is written next to the requested path instead, with a
    ``RuntimeWarning``; the returned path says which file was written.

    Args:
        frames: (height, width, 3) ``uint8`` images, all the same size.
        path: Output file, ending in .mp4, .mov, .mkv or .gif.
        fps: Frame rate in [frames/s] (gif delays are whole centiseconds).

    Returns:
        The path of the written file.

    Raises:
        InvalidInputError: for fps ≤ 0, another suffix, no frames, or an unwritable path.
        RenderError: if imageio is not installed.
    """
    fps = check_positive(fps, "fps", " frames/s")
    path = check_video_path(path)
    imageio = _imageio()
    if path.suffix.lower() != ".gif" and not ffmpeg_available():
        gif = path.with_suffix(".gif")
        warnings.warn(
            f"imageio-ffmpeg is not installed: writing '{gif}' instead of '{path}' "
            "(pip install 'imageio[ffmpeg]' for mp4)",
            RuntimeWarning,
            stacklevel=2,
        )
        path = gif
    if path.suffix.lower() == ".gif":
        options: dict[str, Any] = {"mode": "I", "duration": 1000.0 / fps, "loop": 0}
    else:
        # Even sizes suffice for H.264 in yuv420p; imageio's default of 16 would rescale.
        options = {"fps": fps, "codec": "libx264", "macro_block_size": 2}
    count = 0
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with imageio.get_writer(path, **options) as writer:
            for frame in frames:
                writer.append_data(np.asarray(frame, dtype=np.uint8))
                count += 1
    except OSError as exc:
        raise InvalidInputError(f"cannot write video to '{path}': {exc}") from exc
    if count == 0:
        path.unlink(missing_ok=True)
        raise InvalidInputError(f"no frames to write to '{path}'")
    return path


def render_video(
    result: Result,
    scenario: Scenario,
    path: str | Path,
    fps: float = 30,
    width: int = 640,
    height: int = 480,
    camera: str = "auto",
    progress: bool = True,
    robot: Robot | None = None,
    overlay_text: bool = True,
) -> Path:
    """Render a run and write it to ``path``; arguments as :func:`render_frames`.

    Returns:
        The written file (a .gif if mp4 was asked for without imageio-ffmpeg).
    """
    check_video_path(path)
    frames = render_frames(
        result, scenario, robot, fps, width, height, camera, progress, overlay_text
    )
    return write_video(frames, path, fps)
