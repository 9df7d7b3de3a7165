"""Frames of evaluation episodes written as a GIF (Pillow) or MP4 (imageio's bundled ffmpeg).

GridWorld renders text (``render_mode="ansi"``): each frame is drawn as an image, one cell per
character. highway-env's Intersection renders ``rgb_array`` frames. The SUMO Merge has no render
mode (libsumo runs without a GUI), so it cannot be recorded.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# The render mode each env records with; an env missing here cannot be recorded.
RENDER_MODES = {"prefvec/GridWorld-v0": "ansi", "prefvec/Intersection-v0": "rgb_array"}
CELL_PIXELS = 24
COLOURS = {"@": (220, 40, 40), "G": (40, 80, 220), "#": (60, 170, 60), ".": (245, 245, 245)}
FRAMES_PER_SECOND = 4


def ansi_to_image(text: str) -> np.ndarray:
    """An RGB image of a GridWorld text frame: one coloured square per character."""
    rows = text.splitlines()
    image = np.zeros((len(rows) * CELL_PIXELS, max(map(len, rows)) * CELL_PIXELS, 3), dtype=np.uint8)
    for r, line in enumerate(rows):
        for c, char in enumerate(line):
            image[r * CELL_PIXELS:(r + 1) * CELL_PIXELS, c * CELL_PIXELS:(c + 1) * CELL_PIXELS] = COLOURS.get(char, (0, 0, 0))
    return image


class VideoRecorder:
    """Collects the frames of the first ``episodes`` episodes and writes them to a file."""

    def __init__(self, render_mode: str, episodes: int):
        self.render_mode = render_mode
        self.episodes = episodes
        self.frames: list[np.ndarray] = []
        self.text_frames: list[str] = []

    @classmethod
    def for_env(cls, env_id: str, episodes: int, render_mode: str | None = None) -> "VideoRecorder":
        """A recorder for ``env_id``; ``ValueError`` for an env that cannot render, or not in ``render_mode``."""
        if env_id not in RENDER_MODES:
            recordable = ", ".join(sorted(RENDER_MODES))
            raise ValueError(f"{env_id} cannot be recorded (no render mode); --video works for {recordable}")
        if render_mode is not None and render_mode != RENDER_MODES[env_id]:
            raise ValueError(f"{env_id} renders {RENDER_MODES[env_id]!r}, not {render_mode!r}")
        return cls(RENDER_MODES[env_id], episodes)

    def frame(self, env, episode: int) -> None:
        """Add the env's current frame if ``episode`` is one of the recorded ones."""
        if episode >= self.episodes:
            return
        rendered = env.render()
        if isinstance(rendered, str):
            self.text_frames.append(rendered)
        self.frames.append(ansi_to_image(rendered) if isinstance(rendered, str) else np.asarray(rendered, dtype=np.uint8))

    def save(self, path: str | Path) -> Path:
        """Write the frames to ``path`` (``.gif`` or ``.mp4``)."""
        path = Path(path)
        if not self.frames:
            raise ValueError("no frames were recorded")
        path.parent.mkdir(parents=True, exist_ok=True)
        if path.suffix == ".gif":
            from PIL import Image

            images = [Image.fromarray(frame) for frame in self.frames]
            images[0].save(path, save_all=True, append_images=images[1:], duration=1000 // FRAMES_PER_SECOND, loop=0)
        else:
            import imageio.v2 as imageio

            # H.264 wants even sides; pad by at most one pixel.
            frames = [np.pad(f, ((0, f.shape[0] % 2), (0, f.shape[1] % 2), (0, 0))) for f in self.frames]
            imageio.mimsave(path, frames, fps=FRAMES_PER_SECOND)
        return path
