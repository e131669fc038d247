"""`mp1bench show`'s pictures without a render: a cloud's labels folded to rest / robot /
objects, the env closed; the many-task grid drawn from each task's cloud."""

from types import SimpleNamespace

import numpy as np
from PIL import Image

from mp1bench import registry
from mp1bench.envs import show


class Env:
    def __init__(self, seed, points):
        self.made, self.reset_seed, self.closed = (seed, points), None, False

    def reset(self, seed=None):
        self.reset_seed = seed

    def labelled_clouds(self, sizes):
        (n,) = sizes
        return {n: (np.zeros((n, 3), np.float32), np.arange(n, dtype=np.int16) % 5)}

    def close(self):
        self.closed = True


def test_labels_are_folded_to_three_classes_at_the_seeds_reset(monkeypatch):
    envs = []

    def make_env(task, seed, points):
        envs.append(Env(seed, points))
        return envs[-1]

    suite = SimpleNamespace(make_env=make_env)
    monkeypatch.setattr(registry, "find_task", lambda t: (suite, SimpleNamespace(name="door")))
    cloud, labels = show.labelled_cloud("door-alias", 10, seed=3)
    assert cloud.shape == (10, 3)
    assert labels.tolist() == [0, 1, 2, 2, 2, 0, 1, 2, 2, 2]  # each object: 2
    (env,) = envs
    assert env.made == (3, 10) and env.reset_seed == 3 and env.closed


def test_the_grid_has_one_panel_per_task(monkeypatch, tmp_path):
    drawn = []

    def labelled_cloud(task, points, seed=0):
        drawn.append((task, points))
        rng = np.random.default_rng(len(drawn))
        return rng.normal(size=(points, 3)), rng.integers(0, 3, points)

    monkeypatch.setattr(show, "labelled_cloud", labelled_cloud)
    out = show.figure_tasks(["a", "b", "c"], 20, tmp_path / "docs" / "tasks.png", cols=2)
    assert drawn == [("a", 20), ("b", 20), ("c", 20)]
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (506, 484)  # 2 x 2 panels at 110 dpi
