"""A report is the rendering of its sections: REPORT.md is their lines in order, and the
writer writes every table's and file section's files beside it."""

import pandas as pd

from mp1bench.report import sections as sec


def test_a_report_is_the_rendering_of_its_sections(tmp_path):
    table = pd.DataFrame({"Method": ["MP1"], "x": ["1|2"]})
    sections = [
        *sec.title("Report: t", "Profile p."),
        sec.Heading("Summary"),
        sec.Bullets(("one", "two")),
        sec.Table("t1", table, "Caption.", "A table", files=True),
        sec.Table("t2", table, "Kept.", None),  # written, not shown
        sec.Figure("a figure", "no data (nothing ran)"),
        sec.CsvFile("tables/cells.csv", table),
    ]
    report = sec.write_report(tmp_path, sections)
    assert (
        report.read_text()
        == sec.render(sections)
        == (
            "# Report: t\n\nProfile p.\n\n## Summary\n\n- one\n- two\n\n### A table\n\n"
            "**Caption.**\n\n| Method | x |\n|---|---|\n| MP1 | 1\\|2 |\n\n"
            "Files: `tables/t1.md`, `tables/t1.tex`, `tables/t1.csv`\n\n"
            "### a figure\n\nno data (nothing ran)\n"
        )
    )
    written = sorted(p.name for p in (tmp_path / "tables").iterdir())
    assert written == ["cells.csv", "t1.csv", "t1.md", "t1.tex", "t2.csv", "t2.md", "t2.tex"]
