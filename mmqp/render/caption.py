"""The text overlay of a video frame: time, zone, solver, minimum margin and tick status."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from ..control.solution import Status
from ..simulation import ZONE_NAMES

_STATUS_NAMES = {status.code: status.value for status in Status}
#: Text and box colours (RGB); the box is drawn at 60 % opacity.
TEXT_RGB, BOX_RGB = (255, 255, 255), (0, 0, 0)


def caption(log: dict[str, np.ndarray], k: int, solver: str, backend: str | None) -> str:
    """The overlay text of tick ``k`` of a run's log.

    ``t`` in [s], the solver (and its backend), the zone, the minimum over the obstacles of
    distance minus that obstacle's r_min in [mm], and the tick's status. Keys missing from an
    old log are left out.
    """
    used = solver if backend is None or solver == "closed_form" else f"{solver} ({backend})"
    parts = [f"t = {float(log['t'][k]):6.2f} s", used]
    if "zone" in log:
        zone = int(log["zone"][k])
        parts.append(f"zone {zone}: {ZONE_NAMES.get(zone, '?')}")
    margin = np.asarray(log.get("margin", np.empty((0, 0))))
    if margin.ndim == 2 and margin.shape[1] > 0:
        parts.append(f"margin {1e3 * float(np.min(margin[k])):+.0f} mm")
    if "status" in log:
        parts.append(_STATUS_NAMES.get(int(log["status"][k]), "?"))
    return "   ".join(parts)


def draw_caption(image: np.ndarray, text: str) -> np.ndarray:
    """``image`` (H, W, 3) ``uint8`` with ``text`` on a translucent dark band at its top."""
    height, width = image.shape[:2]
    size = max(10, round(height / 32))  # 15 px at 480 px
    font = ImageFont.load_default(size=size)
    frame = Image.fromarray(image)
    band = Image.new("RGBA", frame.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(band)
    *_, bottom = draw.textbbox((0, 0), text, font=font)
    pad = max(2, size // 3)
    draw.rectangle((0, 0, width, bottom + 2 * pad), fill=(*BOX_RGB, 153))
    draw.text((pad, pad), text, font=font, fill=(*TEXT_RGB, 255))
    return np.asarray(Image.alpha_composite(frame.convert("RGBA"), band).convert("RGB"))
