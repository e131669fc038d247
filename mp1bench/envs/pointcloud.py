"""Pure point-cloud utilities: depth image to world points, box crop, farthest-point sampling."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import fpsample
import numpy as np


def depth_to_points(
    depth: np.ndarray, fovy_deg: float, cam_pos: np.ndarray, cam_mat: np.ndarray
) -> np.ndarray:
    """Back-project a metric depth image into world-frame points.

    `depth` is (H, W) distance along the camera's viewing axis (MuJoCo's depth rendering),
    `fovy_deg` the vertical field of view, `cam_pos` (3,) and `cam_mat` (3, 3) the camera's
    world position and rotation (columns are the camera axes; the camera looks along -z).
    Returns (H*W, 3) float32 points, row-major over the image.
    """
    depth = np.asarray(depth, dtype=np.float32)
    h, w = depth.shape
    cam_points = (_rays(h, w, float(fovy_deg)) * depth[..., None]).reshape(-1, 3)
    rot = np.asarray(cam_mat, dtype=np.float32).reshape(3, 3)
    world = cam_points @ rot.T + np.asarray(cam_pos, dtype=np.float32).reshape(1, 3)
    return world.astype(np.float32, copy=False)


@functools.lru_cache(maxsize=8)
def _rays(h: int, w: int, fovy_deg: float) -> np.ndarray:
    """Return the (H, W, 3) float32 camera-frame rays of unit depth of an image (read-only)."""
    f = (h / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    rays = np.stack([(uu - cx) / f, -(vv - cy) / f, -np.ones_like(uu)], axis=-1)
    rays.setflags(write=False)
    return rays


def crop_mask(points: np.ndarray, lo: Sequence[float], hi: Sequence[float]) -> np.ndarray:
    """Return the (M,) bool mask of the rows of `points` (M, 3) inside the closed box [lo, hi].

    The three per-axis tests are and-ed as bytes rather than by `np.all(axis=1)`, whose
    reduction over a length-3 axis costs four times as much (the same mask)."""
    inside = points >= np.asarray(lo, dtype=points.dtype)
    inside &= points <= np.asarray(hi, dtype=points.dtype)
    axes = inside.view(np.uint8)
    return (axes[:, 0] & axes[:, 1] & axes[:, 2]).view(bool)


def crop(points: np.ndarray, lo: Sequence[float], hi: Sequence[float]) -> np.ndarray:
    """Return the rows of `points` (M, 3) inside the closed box [lo, hi] on every axis."""
    return points[crop_mask(points, lo, hi)]


def farthest_point_sample(points: np.ndarray, n: int, seed: int | None = 0) -> np.ndarray:
    """Return exactly `n` rows of `points` (M, 3) chosen by farthest-point sampling.

    The first point is drawn with `seed` (None: the first row). When M < n all M points are
    kept and the rows are repeated cyclically (0, 1, ..., M-1, 0, 1, ...) up to n, so the
    output shape never depends on the scene. Raises ValueError for an empty cloud or n < 1.
    """
    return points[farthest_point_indices(points, n, seed)]


def farthest_point_indices(points: np.ndarray, n: int, seed: int | None = 0) -> np.ndarray:
    """Return the (n,) int64 row indices `farthest_point_sample` takes (same rules)."""
    m = len(points)
    if n < 1:
        raise ValueError(f"farthest_point_sample needs n >= 1, got {n}")
    if m == 0:
        raise ValueError("farthest_point_sample got an empty point cloud")
    if m <= n:
        return np.arange(n) % m
    start = 0 if seed is None else int(np.random.default_rng(seed).integers(m))
    height = 5 if m > 4096 else 3
    idx = fpsample.bucket_fps_kdline_sampling(
        np.ascontiguousarray(points[:, :3], dtype=np.float32), n, h=height, start_idx=start
    )
    return np.asarray(idx, dtype=np.int64)
