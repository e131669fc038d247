"""Rollout videos: the cloud drawn in a front view (x right, z up) of the crop box, and the GIF
of an episode, RGB beside cloud under a bar that turns green from the success step on."""

import numpy as np
import pytest

from mp1bench.video import BAR, CLOUD_COLOUR, PENDING, SUCCESS, EpisodeVideo, cloud_image

LO, HI = np.zeros(3), np.ones(3)


def test_the_cloud_is_a_front_view_of_the_box():
    cloud = np.array([[0.0, 0.5, 1.0], [1.0, 0.0, 0.0], [2.0, 0.5, 0.5], [0.5, 9.0, -1.0]])
    img = cloud_image(cloud, 10, LO, HI)
    drawn = np.all(img == CLOUD_COLOUR, axis=-1)
    assert drawn[:2, :2].all()  # x = 0, z = 1: the top left corner, 2 x 2 pixels
    assert drawn[9, 9]  # x = 1, z = 0: the bottom right one (clipped to the image)
    assert drawn.sum() == 5  # nothing of the points outside the box in x or z
    assert np.all(img[~drawn] == 255)


def test_an_episode_is_a_gif_with_the_success_bar(tmp_path):
    image = pytest.importorskip("PIL.Image", reason="Pillow writes the GIF")
    video = EpisodeVideo(seed=3)
    for step, grey in ((0, 0), (2, 80), (4, 160)):
        video.add(step, np.full((8, 8, 3), grey), np.array([[0.5, 0.5, 0.5]]))
    path = video.save(tmp_path / "videos" / "ep3.gif", success_step=2, lo=LO, hi=HI)
    with image.open(path) as im:
        assert im.format == "GIF" and im.size == (16, 8 + BAR) and im.n_frames == 3
        bars, panes = [], []
        for i in range(3):
            im.seek(i)
            frame = np.asarray(im.convert("RGB"))
            bars.append(frame[0, 0].tolist())
            panes.append(frame[BAR + 1, 1].tolist())
    assert bars == [PENDING.tolist(), SUCCESS.tolist(), SUCCESS.tolist()]
    assert panes == [[0, 0, 0], [80, 80, 80], [160, 160, 160]]  # the RGB half, frame by frame
