"""Rollout videos (`eval_video=K`): per policy call, the camera's RGB image beside the point
cloud the policy saw, the success step marked, saved as an animated GIF."""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mp1bench.files import write_atomic

CLOUD_COLOUR = np.array([31, 119, 180], dtype=np.uint8)
SUCCESS = np.array([44, 160, 44], dtype=np.uint8)  # green bar once the episode has succeeded
PENDING = np.array([200, 200, 200], dtype=np.uint8)
BAR = 6  # pixels


def cloud_image(cloud: np.ndarray, size: int, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Return a (size, size, 3) uint8 front view (x right, z up) of `cloud` (N, 3) scaled to
    the box [lo, hi] (the task's crop box, so that frames of an episode line up)."""
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    span = np.maximum(hi - lo, 1e-6)
    u = ((cloud[:, 0] - lo[0]) / span[0] * (size - 1)).round().astype(int)
    v = ((hi[2] - cloud[:, 2]) / span[2] * (size - 1)).round().astype(int)
    ok = (u >= 0) & (u < size) & (v >= 0) & (v < size)
    for du in (0, 1):
        for dv in (0, 1):
            img[np.clip(v[ok] + dv, 0, size - 1), np.clip(u[ok] + du, 0, size - 1)] = CLOUD_COLOUR
    return img


@dataclass
class EpisodeVideo:
    """The frames of one evaluation episode, one per policy call."""

    seed: int
    frames: list[tuple[int, np.ndarray, np.ndarray]] = field(default_factory=list)

    def add(self, step: int, rgb: np.ndarray, cloud: np.ndarray) -> None:
        """Keep the frame of the policy call made after `step` env steps."""
        self.frames.append((step, np.asarray(rgb, dtype=np.uint8), np.asarray(cloud)))

    def save(
        self, path: Path, success_step: int | None, lo: np.ndarray, hi: np.ndarray, fps: int = 10
    ) -> Path:
        """Write the GIF: RGB | cloud side by side, a bar on top that turns green from the
        success step on (grey before), the step count in the title bar's length."""
        from PIL import Image

        images = []
        for step, rgb, cloud in self.frames:
            h = rgb.shape[0]
            pane = np.concatenate([rgb, cloud_image(cloud, h, lo, hi)], axis=1)
            bar = np.empty((BAR, pane.shape[1], 3), dtype=np.uint8)
            done = success_step is not None and step >= success_step
            bar[:] = SUCCESS if done else PENDING
            images.append(Image.fromarray(np.concatenate([bar, pane], axis=0)))
        buf = io.BytesIO()
        images[0].save(
            buf,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=1000 // fps,
            loop=0,
        )
        write_atomic(path, buf.getvalue())
        return path
