"""An episode as an animated GIF of its camera frames."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

__all__ = ["save_gif"]


def save_gif(path: Path, frames: list[np.ndarray], fps: float) -> None:
    """Write H×W×3 uint8 frames as a looping GIF at ``fps`` frames per second (nothing for no frames)."""
    if not frames:
        return
    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)
