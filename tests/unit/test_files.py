"""The one atomic write and the JSON-lines helpers: a torn last line survives a crash mid-write,
and a replaced file leaves no temporary behind."""

from mp1bench.files import append_jsonl, read_jsonl, write_jsonl


def test_a_torn_last_line_is_skipped_and_repaired_by_the_next_append(tmp_path):
    path = tmp_path / "evals.jsonl"
    append_jsonl(path, {"epoch": 0, "success_rate": 0.5})
    append_jsonl(path, {"epoch": 1, "success_rate": 0.7})
    with open(path, "ab") as f:  # a crash half way through the third line
        f.write(b'{"epoch": 2, "succ')
    assert [r["epoch"] for r in read_jsonl(path)] == [0, 1]
    append_jsonl(path, {"epoch": 3, "success_rate": 0.9})
    lines = path.read_bytes().split(b"\n")
    assert lines[2] == b'{"epoch": 2, "succ' and lines[-1] == b""  # torn line ended, not merged
    assert [r["epoch"] for r in read_jsonl(path)] == [0, 1, 3]


def test_write_jsonl_replaces_the_file_and_keeps_nan(tmp_path):
    path = tmp_path / "train_log.jsonl"
    append_jsonl(path, {"epoch": 0, "loss": 1.0})
    write_jsonl(path, [{"epoch": 5, "loss": float("nan")}])
    (rec,) = read_jsonl(path)
    assert rec["epoch"] == 5 and rec["loss"] != rec["loss"]
    assert not list(tmp_path.glob("*.tmp*"))  # the atomic write left no temporary file
    assert read_jsonl(tmp_path / "absent.jsonl") == []


def test_atomic_writes_get_the_usual_file_mode(tmp_path):
    import os
    import stat

    from mp1bench.files import write_atomic

    write_atomic(tmp_path / "a.json", b"{}")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o666 & ~mask
