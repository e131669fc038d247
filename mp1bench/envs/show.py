"""Pictures of what a policy sees: a task's point cloud, coloured by robot / objects / the rest
(`mp1bench show`), one task in three views or many tasks at a glance."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mp1bench import registry
from mp1bench.files import write_atomic

COLOURS = {0: "#9e9e9e", 1: "#1f77b4", 2: "#d62728"}  # rest, robot, objects
NAMES = {0: "rest", 1: "robot", 2: "objects"}
VIEWS = (("top (x, y)", 0, 1), ("front (x, z)", 0, 2), ("side (y, z)", 1, 2))


def labelled_cloud(task: str, points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Return (cloud (points, 3), class per point: 0 rest, 1 robot, 2 objects) of `task` at
    the reset of evaluation-style seed `seed`."""
    suite, info = registry.find_task(task)
    env = suite.make_env(info.name, seed, points)
    try:
        env.reset(seed=seed)
        cloud, labels = env.labelled_clouds((points,))[points]
    finally:
        env.close()
    return cloud, np.minimum(labels, 2)


def _scatter(ax: Any, cloud: np.ndarray, labels: np.ndarray, i: int, j: int) -> None:
    for cls in (0, 1, 2):  # objects drawn last, on top
        sel = labels == cls
        ax.scatter(cloud[sel, i], cloud[sel, j], s=4, c=COLOURS[cls], label=NAMES[cls])
    ax.set_aspect("equal", adjustable="datalim")


def figure_task(task: str, points: int, out: Path, seed: int = 0) -> Path:
    """Write the three-view figure of `task`'s cloud to `out` (PNG); return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cloud, labels = labelled_cloud(task, points, seed)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    for ax, (title, i, j) in zip(axes, VIEWS):
        _scatter(ax, cloud, labels, i, j)
        ax.set_title(title, fontsize=10)
        ax.tick_params(labelsize=7)
    n_obj = int(np.sum(labels == 2))
    fig.suptitle(f"{task}: {points} points, {n_obj} on the task's objects (seed {seed})")
    axes[0].legend(loc="upper right", fontsize=8, markerscale=2)
    fig.tight_layout()
    return _save(fig, out)


def figure_tasks(tasks: Sequence[str], points: int, out: Path, cols: int = 7) -> Path:
    """Write one front view per task in a grid (the Table-1 tasks at a glance) to `out`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = -(-len(tasks) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(2.3 * cols, 2.2 * rows), squeeze=False)
    for ax, task in zip(axes.flat, tasks):
        cloud, labels = labelled_cloud(task, points)
        _scatter(ax, cloud, labels, 0, 2)
        ax.set_title(f"{task} ({int(np.sum(labels == 2))})", fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    for ax in list(axes.flat)[len(tasks) :]:
        ax.axis("off")
    fig.suptitle(
        f"Front view (x, z) of each task's {points}-point cloud at reset: robot blue, "
        "the task's objects red (their point count in brackets), the rest grey",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, out)


def _save(fig: Any, out: Path) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    write_atomic(Path(out), buf.getvalue())
    return Path(out)
