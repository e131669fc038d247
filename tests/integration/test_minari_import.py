"""The Minari importer: a dataset recorded here in Minari's layout round-trips to a demo store."""

import sys

import numpy as np
import pytest

from mp1bench.data.minari_import import import_minari
from mp1bench.data.store import read_store
from mp1bench.errors import UserError
from tasks.adroit import SUITE

h5py = pytest.importorskip("h5py", reason="h5py (the `minari` extra) is not installed")

STEPS = 6


def _record_minari_dataset(root, episodes=2, seed=3):
    """Write a door dataset as Minari records D4RL Adroit: infos/state with T + 1 rows.

    Returns the recorded (actions, qpos) per episode."""
    env = SUITE.make_env("door", seed=seed, num_points=16)
    rng = np.random.default_rng(seed)
    recorded = []
    (root / "data").mkdir(parents=True)
    try:
        with h5py.File(root / "data" / "main_data.hdf5", "w") as h5:
            h5.attrs["dataset_id"] = "D4RL/door/test-v0"
            for e in range(episodes):
                env.reset(seed=seed + e)
                states = [env.raw.get_env_state()]
                actions = rng.uniform(-1, 1, (STEPS, 28)).astype(np.float32)
                success = [False]
                for action in actions:
                    _, _, _, _, info = env.step(action)
                    states.append(env.raw.get_env_state())
                    success.append(info["success"])
                group = h5.create_group(f"episode_{e}")
                group["actions"] = actions
                group["observations"] = np.zeros((STEPS + 1, 39))
                group["rewards"] = np.zeros(STEPS)
                group["terminations"] = np.zeros(STEPS, dtype=bool)
                group["truncations"] = np.zeros(STEPS, dtype=bool)
                group["infos/success"] = np.array(success)
                for key in ("qpos", "qvel", "door_body_pos"):
                    group[f"infos/state/{key}"] = np.stack([s[key] for s in states])
                recorded.append((actions, np.stack([s["qpos"] for s in states])))
    finally:
        env.close()
    return recorded


@pytest.mark.slow
def test_import_round_trips_states_and_actions(tmp_path):
    recorded = _record_minari_dataset(tmp_path / "door-test")
    path = import_minari("door", tmp_path / "door-test", points=64, root=tmp_path / "out")
    assert path == tmp_path / "out" / "adroit" / "adroit-door" / "n2_p64_s0.zarr"
    store = read_store(path)
    assert store.n_episodes == 2 and store.n_steps == 2 * STEPS
    assert store.arrays["point_cloud"].shape == (2 * STEPS, 64, 3)
    assert store.attrs["source"]["dataset_id"] == "D4RL/door/test-v0"
    assert store.attrs["task"] == "adroit-door" and store.attrs["success"] == [False, False]
    env = SUITE.make_env("door", seed=0, num_points=16)
    try:
        for i, (actions, qpos) in enumerate(recorded):
            ep = store.episode(i)
            np.testing.assert_array_equal(ep["action"], actions)
            np.testing.assert_allclose(ep["agent_pos"], qpos[:STEPS, 4:28], atol=1e-6)
            # replaying the imported actions from the first imported state gives the same states
            env.reset(seed=0)
            with h5py.File(tmp_path / "door-test" / "data" / "main_data.hdf5") as h5:
                state = h5[f"episode_{i}/infos/state"]
                env.raw.set_env_state({k: state[k][0] for k in state})
            for t, action in enumerate(ep["action"]):
                env.step(action)
                np.testing.assert_allclose(env.data.qpos, qpos[t + 1], atol=1e-8)
    finally:
        env.close()


@pytest.mark.slow
def test_cli_imports_and_refuses_bad_input(tmp_path, capsys):
    from mp1bench.cli import main

    _record_minari_dataset(tmp_path / "ds", episodes=1)
    out = str(tmp_path / "out")
    assert (
        main(["import-minari", "door", str(tmp_path / "ds"), "--points", "32", "--data", out]) == 0
    )
    assert capsys.readouterr().out.strip() == f"{out}/adroit/adroit-door/n1_p32_s0.zarr"
    args = ["import-minari", "adroit-hammer", str(tmp_path / "ds"), "--data", out]
    assert main(args) == 2  # door actions (28) do not fit the hammer (26)
    assert "takes 26" in capsys.readouterr().err
    assert main(["import-minari", "door", str(tmp_path / "missing"), "--data", out]) == 2
    assert "no Minari dataset" in capsys.readouterr().err


def test_missing_h5py_is_a_one_line_hint(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "h5py", None)
    with pytest.raises(UserError, match=r"pip install 'mp1bench\[minari\]'"):
        import_minari("door", tmp_path)
