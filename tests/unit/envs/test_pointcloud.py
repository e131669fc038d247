"""Tests of depth back-projection, cropping and farthest-point sampling."""

import math

import numpy as np
import pytest

from mp1bench.envs.pointcloud import crop, depth_to_points, farthest_point_sample


def test_depth_of_a_plane_back_projects_onto_the_plane():
    # camera at height 2 looking straight down (-z camera axis = world -z): identity rotation
    depth = np.full((16, 24), 2.0, dtype=np.float32)
    pts = depth_to_points(depth, 60.0, np.array([0.5, -0.5, 2.0]), np.eye(3))
    assert pts.shape == (16 * 24, 3) and pts.dtype == np.float32
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-6)
    # the image spans 2 * depth * tan(fovy / 2) vertically, centred under the camera
    half = 2.0 * math.tan(math.radians(30.0))
    f = 8 / math.tan(math.radians(30.0))
    np.testing.assert_allclose(pts[:, 1].max() - (-0.5), half * (7.5 / 8), rtol=1e-5)
    np.testing.assert_allclose(pts[:, :2].mean(0), [0.5, -0.5], atol=1e-6)
    # row 0 is the top of the image (+y in the camera frame), column 0 its left (-x)
    assert pts[0, 1] > pts[-1, 1] and pts[0, 0] < pts[23, 0]
    np.testing.assert_allclose(pts[1, 0] - pts[0, 0], 2.0 / f, rtol=1e-5)


def test_rotated_camera_moves_points_with_it():
    depth = np.ones((4, 4), dtype=np.float32)
    rot = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], dtype=float)  # camera looks along +y
    pts = depth_to_points(depth, 90.0, np.zeros(3), rot)
    np.testing.assert_allclose(pts[:, 1], 1.0, atol=1e-6)


def test_crop_keeps_only_points_in_the_box():
    pts = np.array([[0, 0, 0], [1, 1, 1], [0.5, 0.5, 2.0], [-0.1, 0.5, 0.5]], dtype=np.float32)
    out = crop(pts, [0, 0, 0], [1, 1, 1])
    np.testing.assert_array_equal(out, pts[:2])


def test_fps_returns_n_spread_points():
    rng = np.random.default_rng(0)
    # a dense cluster plus four far corners: FPS must pick the corners, random picks would not
    cluster = rng.normal(0, 0.01, size=(5000, 3)).astype(np.float32)
    corners = np.array([[5, 5, 0], [-5, 5, 0], [5, -5, 0], [-5, -5, 0]], dtype=np.float32)
    pts = np.concatenate([cluster, corners])
    out = farthest_point_sample(pts, 16, seed=0)
    assert out.shape == (16, 3)
    assert all((np.abs(out - c).sum(1) < 1e-6).any() for c in corners)
    grid = rng.uniform(0, 1, size=(20000, 3)).astype(np.float32)
    sub = farthest_point_sample(grid, 64, seed=1)
    d = np.linalg.norm(sub[:, None] - sub[None], axis=-1) + np.eye(64) * 9
    rand = grid[:64]
    dr = np.linalg.norm(rand[:, None] - rand[None], axis=-1) + np.eye(64) * 9
    assert d.min() > 2 * dr.min()  # the closest FPS pair is far apart compared with random


def test_fps_pads_small_clouds_by_repetition():
    pts = np.arange(9, dtype=np.float32).reshape(3, 3)
    out = farthest_point_sample(pts, 7)
    assert out.shape == (7, 3)
    np.testing.assert_array_equal(out, pts[[0, 1, 2, 0, 1, 2, 0]])
    with pytest.raises(ValueError):
        farthest_point_sample(pts[:0], 4)


def test_crop_mask_equals_the_all_axes_test_on_the_box_edges():
    # the byte-wise and of the three axes is the same mask as np.all over them, edges included
    from mp1bench.envs.pointcloud import crop_mask

    rng = np.random.default_rng(0)
    lo, hi = np.array([-0.5, -0.2, 0.0], np.float32), np.array([0.5, 0.6, 0.45], np.float32)
    pts = rng.uniform(-1, 1, (5000, 3)).astype(np.float32)
    pts[:300] = np.where(rng.random((300, 3)) < 0.5, lo, hi)  # points exactly on the faces
    pts[300:310, 1] = np.nan
    expected = np.all((pts >= lo) & (pts <= hi), axis=1)
    got = crop_mask(pts, lo, hi)
    assert got.dtype == bool and got.shape == (5000,)
    np.testing.assert_array_equal(got, expected)
    assert 0 < got.sum() < len(pts)


def test_back_projection_with_cached_rays_matches_the_formula_for_several_cameras():
    rng = np.random.default_rng(1)
    for h, w, fovy in ((16, 24, 60.0), (128, 128, 45.0), (16, 24, 60.0)):
        depth = rng.uniform(0.5, 2.0, (h, w)).astype(np.float32)
        pos = rng.normal(size=3).astype(np.float32)
        rot = np.linalg.qr(rng.normal(size=(3, 3)))[0].astype(np.float32)
        f = (h / 2.0) / math.tan(math.radians(fovy) / 2.0)
        uu, vv = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        rays = np.stack([(uu - (w - 1) / 2) / f, -(vv - (h - 1) / 2) / f, -np.ones_like(uu)], -1)
        expected = (rays * depth[..., None]).reshape(-1, 3) @ rot.T + pos
        np.testing.assert_array_equal(depth_to_points(depth, fovy, pos, rot), expected)
