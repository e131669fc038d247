"""The README stays true: its results block is the reports' own text, every relative link
resolves inside the repository, and every command its code blocks show exists."""

from __future__ import annotations

import importlib.util
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

from mp1bench.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = [README, ROOT / "docs" / "GUIDE.md", ROOT / "docs" / "ARCHITECTURE.md"]


def _code_lines(text: str) -> list[str]:
    blocks = re.findall(r"```(?:bash|sh)\n(.*?)```", text, flags=re.S)
    return [ln.split("#")[0].strip() for b in blocks for ln in b.splitlines() if ln.strip()]


def test_the_results_block_is_the_reports_own_text():
    spec = importlib.util.spec_from_file_location(
        "readme_results", ROOT / "scripts" / "readme_results.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    text = README.read_text()
    start, end = text.index(module.BEGIN), text.index(module.END) + len(module.END)
    assert text[start:end] == module.block(), "run python scripts/readme_results.py"


def _sentences(markdown: str) -> list[str]:
    """Return the prose sentences of `markdown`: tables, figures, headings and comments left
    out, each list item its own text, markup stripped."""
    out = []
    for para in re.split(r"\n\s*\n", markdown):
        if para.lstrip().startswith(("|", "![", "<!--", "#")):
            continue
        for item in re.split(r"\n- ", para):
            text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", re.sub(r"[*`]", "", item))
            out += re.split(r"(?<=[.!?])\s+(?=[A-Z(])", text.replace("\n", " "))
    return out


def test_no_sentence_of_the_results_block_runs_past_40_words():
    text = README.read_text()
    block = text[text.index("<!-- results:begin") : text.index("<!-- results:end")]
    long = [s for s in _sentences(block) if len(s.split()) > 40]
    assert not long, long
    assert len(_sentences("A b. C d: e.\n- F g.\n\n| x |")) == 3  # the splitter itself


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_relative_link_resolves(doc):
    for target in re.findall(r"\]\(([^)\s]+)\)", doc.read_text()):
        path = target.split("#")[0]
        if path and not path.startswith(("http://", "https://", "mailto:")):
            assert (doc.parent / path).exists(), f"{doc.name} links to missing {target}"
    assert "../shared" not in doc.read_text()  # nothing outside the repository


def test_every_command_in_the_readme_exists():
    parser = build_parser()
    commands = set(parser._subparsers._group_actions[0].choices)  # noqa: SLF001
    targets = set(
        re.findall(r"^([a-z][\w-]*(?: [a-z][\w-]*)*):", (ROOT / "Makefile").read_text(), re.M)
    )
    targets = {t for line in targets for t in line.split()}
    for line in _code_lines(README.read_text()):
        words = shlex.split(line)
        if words[0] == "mp1bench":
            assert words[1] in commands, line
            _, extra = parser.parse_known_args(words[1:])  # exits on a bad value
            assert all("=" in e and not e.startswith("-") for e in extra), (line, extra)
        elif words[0] == "make":
            assert words[1] in targets, line


@pytest.mark.parametrize("target", ["scaling", "ablations"])
def test_the_report_targets_train_nothing(target):
    """`make scaling` / `make ablations` rebuild a report from the records (what the README and
    the table1 report send a newcomer to); only their `-sweep` twins train."""
    if shutil.which("make") is None:
        pytest.skip("no make on this machine")
    shown = subprocess.run(
        ["make", "-n", target],  # -n: print the recipes, run nothing
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout.splitlines()  # fmt: skip
    runs = [ln for ln in shown if "mp1bench " in ln]
    assert runs and all(" report " in ln and " sweep " not in ln for ln in runs), shown
    assert not any("scripts/" in ln for ln in shown), shown
    sweep = subprocess.run(
        ["make", "-n", f"{target}-sweep"],
        cwd=ROOT, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert f"scripts/{target}.sh" in sweep


def test_the_demo_run_the_readme_and_makefile_name_is_the_demo_trains():
    """`make demo` trains MP1 on door-open at the cpu profile, seed 0: the run id the README's
    examples and the Makefile name is that run's (a changed spec would leave them stale)."""
    from mp1bench.profiles import resolve

    run_id = resolve("mp1", "door-open", 0, "cpu")[0].run_id
    makefile = (ROOT / "Makefile").read_text()
    assert f"DEMO_RUN := {run_id}" in makefile
    assert "train mp1 door-open --profile cpu --seed 0 --results results/demo" in makefile
    readme = README.read_text()
    assert readme.count(run_id) >= 3 and "results/demo" in readme


def test_the_readmes_python_snippet_runs_on_a_trained_run(tmp_path):
    """The README's Python block, with the demo run's path pointed at a smoke run trained
    here (same code path, tiny net): it loads, builds its inputs from policy.shapes and acts."""
    import os

    from mp1bench.cli import main
    from mp1bench.profiles import resolve

    results = tmp_path / "results"
    args = ["train", "mp1", "reach", "--profile", "smoke", "--results", str(results)]
    assert main([*args, "--data", str(tmp_path / "data")]) == 0
    run = results / "runs" / resolve("mp1", "reach", 0, "smoke")[0].run_id
    (block,) = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    demo = re.search(r'load_policy\("([^"]+)"\)', block).group(1)
    assert os.path.basename(demo) == resolve("mp1", "door-open", 0, "cpu")[0].run_id
    scope: dict = {}
    exec(block.replace(demo, str(run)), scope)  # noqa: S102
    assert scope["actions"].shape == (1, 3, 4) and scope["policy"].run_spec.task == "reach"
