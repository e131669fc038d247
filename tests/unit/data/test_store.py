"""Tests of the zarr demo store: round trip, corrupt stores, and never overwriting."""

import json
import shutil

import numpy as np
import pytest
import zarr

from mp1bench.data.store import read_store, write_store
from mp1bench.errors import UserError


def episodes(lengths=(3, 5)):
    rng = np.random.default_rng(0)
    return [
        {
            "point_cloud": rng.normal(size=(t, 6, 3)),
            "agent_pos": rng.normal(size=(t, 9)),
            "action": rng.uniform(-1, 1, size=(t, 4)),
        }
        for t in lengths
    ]


def test_round_trip(tmp_path):
    eps = episodes()
    path = write_store(tmp_path / "d.zarr", eps, {"seeds": [4, 6], "crop_min": (0.0, 1.0, 2.0)})
    store = read_store(path)
    np.testing.assert_array_equal(store.episode_ends, [3, 8])
    assert store.episode_ends.dtype == np.int64
    for key in ("point_cloud", "agent_pos", "action"):
        assert store.arrays[key].dtype == np.float32
        np.testing.assert_allclose(store.episode(1)[key], eps[1][key], rtol=1e-6)
    assert store.attrs["seeds"] == [4, 6] and store.attrs["crop_min"] == [0.0, 1.0, 2.0]
    root = zarr.open_group(str(path), mode="r")
    assert root.metadata.zarr_format == 2 and "state" in root["data"]  # DP3's layout
    assert [p.name for p in tmp_path.iterdir()] == ["d.zarr"]  # no temporary folder left


def one_line_error(path) -> str:
    with pytest.raises(UserError) as err:
        read_store(path)
    message = str(err.value)
    assert "\n" not in message and str(path) in message
    return message


def test_deleted_array_is_reported(tmp_path):
    path = write_store(tmp_path / "d.zarr", episodes(), {})
    shutil.rmtree(path / "data" / "action")
    assert "data/action" in one_line_error(path)


def test_missing_chunk_is_truncation(tmp_path):
    path = write_store(tmp_path / "d.zarr", episodes((150, 100)), {})
    (path / "data" / "state" / "1.0").unlink()
    assert "truncated" in one_line_error(path)


def test_wrong_episode_ends_are_reported(tmp_path):
    path = write_store(tmp_path / "d.zarr", episodes(), {})
    root = zarr.open_group(str(path), mode="r+")
    root["meta/episode_ends"][...] = np.array([5, 3])
    assert "episode_ends" in one_line_error(path)
    root["meta/episode_ends"][...] = np.array([3, 7])
    assert "episode_ends" in one_line_error(path)


def test_object_dtype_is_refused(tmp_path):
    path = write_store(tmp_path / "d.zarr", episodes(), {})
    meta_file = path / "data" / "action" / ".zarray"
    meta = json.loads(meta_file.read_text())
    meta.update(dtype="|O", filters=[{"id": "pickle", "protocol": 5}])
    meta_file.write_text(json.dumps(meta))
    assert "object dtype" in one_line_error(path)


def test_missing_store_and_never_overwrite(tmp_path):
    assert "no demo store" in one_line_error(tmp_path / "absent.zarr")
    path = write_store(tmp_path / "d.zarr", episodes(), {"v": 1})
    before = {p: p.stat().st_mtime_ns for p in path.rglob("*")}
    with pytest.raises(UserError, match="already exists"):
        write_store(path, episodes((2,)), {"v": 2})
    assert {p: p.stat().st_mtime_ns for p in path.rglob("*")} == before
    assert read_store(path).attrs["v"] == 1


def test_a_store_whose_meta_says_more_points_than_it_holds_is_refused(tmp_path):
    from mp1bench.data.store import check_store

    path = write_store(tmp_path / "d.zarr", episodes(), {"points": 512})
    with pytest.raises(UserError, match="meta says 512 points per cloud but its clouds hold 6"):
        check_store(read_store(path), 6, 9, 4)
    fine = write_store(tmp_path / "e.zarr", episodes(), {"points": 6})
    check_store(read_store(fine), 6, 9, 4)


def test_a_stale_store_that_is_a_symlink_is_unlinked_not_its_target(tmp_path):
    from mp1bench.data.demos import _remove_store

    target = write_store(tmp_path / "elsewhere.zarr", episodes(), {})
    link = tmp_path / "data" / "d.zarr"
    link.parent.mkdir()
    link.symlink_to(target)
    _remove_store(link)
    assert not link.exists() and not link.is_symlink() and target.exists()
    assert [p.name for p in link.parent.iterdir()] == []  # nothing renamed aside
