"""Interactive replay of a run in MuJoCo's passive viewer, with the video's overlays (needs a display)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RenderError
from ..robot import Robot
from ..scenario import Scenario, load_scenario
from ..simulation import simulate
from .overlays import add_run_overlays
from .video import fixed_camera, frame_indices, render_model, resolve_camera

NO_DISPLAY_MESSAGE = (
    "no display found: use `mmqp run NAME --video out.mp4` to render a video instead"
)
#: Replay rate in [frames/s] of simulated time (played in real time).
VIEWER_FPS = 30.0
# GLFW key codes, as passed to ``key_callback``.
KEY_SPACE, KEY_RIGHT, KEY_BACKSPACE = 32, 262, 259


def has_display() -> bool:
    """Whether an X11 or Wayland display is available (``DISPLAY`` / ``WAYLAND_DISPLAY``)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


@dataclass
class Playback:
    """Replay state driven by the keyboard: space pauses, → steps, backspace restarts.

    Attributes:
        n_frames: Number of frames of the replay.
        frame: Current frame index.
        paused: Whether playback is paused.
    """

    n_frames: int
    frame: int = 0
    paused: bool = False

    def on_key(self, key: int) -> None:
        """``key_callback`` of :func:`mujoco.viewer.launch_passive` (GLFW key codes)."""
        if key == KEY_SPACE:
            self.paused = not self.paused
        elif key == KEY_RIGHT and self.paused:
            self.frame = min(self.frame + 1, self.n_frames - 1)
        elif key == KEY_BACKSPACE:
            self.frame = 0

    def advance(self) -> None:
        """Move one frame on unless paused or at the end (the last frame is held)."""
        if not self.paused:
            self.frame = min(self.frame + 1, self.n_frames - 1)


def view(
    scenario: Scenario | str | Path,
    solver: str = "closed_form",
    backend: str = "daqp",
    robot: Robot | None = None,
    progress: bool = True,
) -> None:
    """Simulate a scenario, then replay it in MuJoCo's viewer with the overlays.

    Keys: space pauses/resumes, → steps one frame while paused, backspace restarts. Closing
    the window returns. On macOS, run under ``mjpython`` (a MuJoCo requirement).

    Args:
        scenario: A :class:`Scenario`, a shipped scenario name or a TOML path.
        solver: ``"closed_form"``, ``"qp_equivalent"`` or ``"qp"``.
        backend: QP backend name (QP solvers).
        robot: The robot; the paper's MiR100 + UR10 if omitted.
        progress: Show a progress bar while simulating.

    Raises:
        RenderError: without a display, with :data:`NO_DISPLAY_MESSAGE`.
    """
    if not has_display():
        raise RenderError(NO_DISPLAY_MESSAGE)
    import mujoco.viewer  # imports GLFW: only once a display is known to exist

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    robot = Robot.mir100_ur10() if robot is None else robot
    result = simulate(scenario, solver=solver, backend=backend, robot=robot, progress=progress)
    log = result.log
    indices = frame_indices(np.asarray(log["t"], dtype=float), VIEWER_FPS)
    tracking = resolve_camera("auto", log) == "track"
    model = render_model(robot.model)
    data = mujoco.MjData(model)
    playback = Playback(len(indices))
    with mujoco.viewer.launch_passive(model, data, key_callback=playback.on_key) as viewer:
        camera = fixed_camera(model, robot, log)
        viewer.cam.lookat[:] = camera.lookat
        viewer.cam.distance, viewer.cam.azimuth = camera.distance, camera.azimuth
        viewer.cam.elevation = camera.elevation
        while viewer.is_running():
            start = time.perf_counter()
            with viewer.lock():
                k = int(indices[playback.frame])
                data.qpos[:] = log["q"][k]
                mujoco.mj_kinematics(model, data)
                if tracking and not playback.paused:
                    viewer.cam.lookat[:2] = log["q"][k][:2]
                viewer.user_scn.ngeom = 0
                add_run_overlays(viewer.user_scn, robot, scenario, log, k)
            viewer.sync()
            playback.advance()
            time.sleep(max(0.0, 1.0 / VIEWER_FPS - (time.perf_counter() - start)))
