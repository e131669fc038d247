"""Table cells and files: mean±std (the mean alone over one seed), partial and missing cells,
captions that say how the numbers were made, and Markdown/LaTeX/CSV that keep every cell."""

import pandas as pd

from mp1bench.report import tables as tb


def test_a_cell_says_what_it_holds():
    assert tb.fmt_pm(51.66, 2.04) == "51.7±2.0" and tb.fmt_pm(51.66, float("nan")) == "51.7"
    assert tb.fmt_pm(float("nan"), 1.0) == "—" and tb.fmt_pm(None, None) == "—"
    three = {"mean": 40.0, "std": 5.0, "done": 4, "total": 4, "seeds": 3}
    assert tb.cell(three, "78.9±2.1") == "40.0±5.0 (paper 78.9±2.1)"
    one = {**three, "seeds": 1}  # a std over one seed is 0 by construction: not printed
    assert tb.cell(one, None) == "40.0"
    assert tb.cell({**three, "done": 2}, None) == "40.0±5.0 [2/4 tasks]"
    assert tb.cell(None, "100±0") == "— missing (paper 100±0)"
    assert tb.cell({**three, "done": 0}, None) == tb.MISSING


def test_a_caption_names_profile_epochs_episodes_seeds_and_scale():
    prov = {"profiles": ["cpu"], "epochs": [15], "episodes": [10], "seeds": [0], "done": 3,
            "total": 4}  # fmt: skip
    text = tb.caption_of("Table 1", prov, "extra words.")
    assert text.startswith("Table 1. extra words. Profile cpu; epochs 15; 10 episodes")
    assert "seeds 0; 3/4 runs done" in text and "One seed: means without ±" in text
    assert "Reduced profile: not comparable to the paper's numbers." in text
    paper = tb.caption_of("T", {**prov, "profiles": ["paper"], "seeds": [0, 1, 2]})
    assert "Reduced" not in paper and "One seed" not in paper
    assert "Reduced" in tb.caption_of("T", {**prov, "profiles": ["no-such-profile"]})


def test_written_tables_keep_every_cell_in_three_formats(tmp_path):
    table = pd.DataFrame({"Method": ["MP1", "a|b"], "Success %": ["40.0±5.0", "— missing"]})
    md, tex, csv = tb.write_table(table, "t", "Cap: 10% & more", tmp_path)
    text = md.read_text()
    assert text.startswith("**Cap: 10% & more**") and "| a\\|b | — missing |" in text
    latex = tex.read_text()
    assert r"Cap: 10\% \& more" in latex and r"40.0$\pm$5.0" in latex and "--- missing" in latex
    assert r"\label{tab:t}" in latex and latex.count(r"\\") == 3  # header and two rows
    assert pd.read_csv(csv).equals(table)
