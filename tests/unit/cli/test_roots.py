"""A results root that is a file gets one line from every command, and `status` names the
root it read and labels a variant's score as the re-evaluation it is."""

import pytest

from mp1bench.cli import main
from mp1bench.runner.status import describe


@pytest.mark.parametrize(
    "args",
    [
        ["status", "mini"],
        ["report", "mini"],
        ["sweep", "mini", "--dry-run"],
        ["train", "mp1", "reach", "--profile", "smoke"],
    ],
    ids=lambda a: a[0],
)
def test_a_results_path_that_is_a_file_is_one_line(args, tmp_path, capsys):
    afile = tmp_path / "results.txt"
    afile.write_text("not a folder")
    assert main([*args, "--results", str(afile)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a file, not a folder" in err, err
    assert afile.read_text() == "not a folder"


def test_status_names_the_root_it_read(tmp_path, capsys):
    (tmp_path / "records").mkdir()
    assert main(["status", "mini", "--results", str(tmp_path)]) == 0
    assert f"records read from {tmp_path.resolve()}" in capsys.readouterr().out


def test_a_variants_score_is_a_re_evaluation_not_a_top5():
    assert describe({"state": "done", "success": 0.5}) == "top-5 0.50"
    assert describe({"state": "done", "success": 0.5, "variant_of": "nfe=2"}) == (
        "re-evaluation 0.50"
    )
