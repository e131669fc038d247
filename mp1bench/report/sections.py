"""A report as a list of sections, and the one writer of every report.

A builder returns sections (headings, paragraphs, bullet lists, tables, figures, and the files
a report keeps beside REPORT.md); `render` lays them out as REPORT.md's Markdown and
`write_report` writes each table's files, each file section and REPORT.md into a folder."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from mp1bench.report import tables as tb


@dataclass(frozen=True)
class Heading:
    """A heading (`level` 1: the report's title, 2: a part, 3: a table's or figure's)."""

    text: str
    level: int = 2

    def lines(self) -> list[str]:
        return [f"{'#' * self.level} {self.text}", ""]


@dataclass(frozen=True)
class Paragraph:
    """One paragraph of text."""

    text: str

    def lines(self) -> list[str]:
        return [self.text, ""]


@dataclass(frozen=True)
class Bullets:
    """A bulleted list (no items: only the blank line that ends a list)."""

    items: tuple[str, ...]

    def lines(self) -> list[str]:
        return [*(f"- {item}" for item in self.items), ""]


@dataclass(frozen=True)
class Table:
    """A table written to tables/<name>.{md,tex,csv} under `caption`. With a `title` it is
    shown in REPORT.md under that heading (`shown` rows under `shown_caption` where they
    differ from the file's), followed by `after` lines and the line naming its files
    (`files`); `linked` (what a row is) links its file instead of showing its rows."""

    name: str
    frame: pd.DataFrame
    caption: str
    title: str | None = None
    after: tuple[str, ...] = ()
    files: bool = False
    shown: pd.DataFrame | None = None
    shown_caption: str | None = None
    linked: str = ""

    def lines(self) -> list[str]:
        if self.title is None:
            return []
        if self.linked:
            link = f"[tables/{self.name}.md](tables/{self.name}.md)"
            text = f"{len(self.frame)} rows, one per {self.linked}: {link} (also `.csv`, `.tex`)."
            return [f"### {self.title}", "", text, ""]
        shown = self.frame if self.shown is None else self.shown
        body = tb.to_markdown(shown, self.shown_caption or self.caption)
        files = ", ".join(f"`tables/{self.name}.{ext}`" for ext in ("md", "tex", "csv"))
        return [
            f"### {self.title}",
            "",
            body,
            *self.after,
            *([f"Files: {files}"] if self.files else []),
            "",
        ]

    def write(self, out_dir: Path) -> None:
        tb.write_table(self.frame, self.name, self.caption, out_dir / "tables")


@dataclass(frozen=True)
class Figure:
    """A figure already drawn (`result`: its PNG) or the reason it is not (`result`: text),
    under its heading; `alt` is the image's text (default: the title)."""

    title: str
    result: Path | str
    alt: str | None = None

    def lines(self) -> list[str]:
        if isinstance(self.result, Path):
            body = f"![{self.alt or self.title}](figures/{self.result.name})"
        else:
            body = self.result
        return [f"### {self.title}", "", body, ""]


@dataclass(frozen=True)
class TextFile:
    """A text file beside REPORT.md (e.g. tables/summary.md, what the README shows)."""

    path: str
    text: str

    def lines(self) -> list[str]:
        return []

    def write(self, out_dir: Path) -> None:
        target = out_dir / self.path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(self.text)


@dataclass(frozen=True)
class CsvFile:
    """A data frame kept beside REPORT.md as CSV (every cell or evaluation behind it)."""

    path: str
    frame: pd.DataFrame

    def lines(self) -> list[str]:
        return []

    def write(self, out_dir: Path) -> None:
        target = out_dir / self.path
        target.parent.mkdir(parents=True, exist_ok=True)
        self.frame.to_csv(target, index=False)


Section = Heading | Paragraph | Bullets | Table | Figure | TextFile | CsvFile


def title(text: str, caption: str) -> list[Section]:
    """Return a report's opening: its title and the line on how its numbers were obtained."""
    return [Heading(text, 1), Paragraph(caption)]


def not_done(heading: str, cells: int) -> list[Section]:
    """Return a table's place when every cell it would show is missing."""
    return [Heading(heading, 3), Paragraph(f"No run of it is done yet ({cells} cells).")]


def render(sections: Iterable[Section]) -> str:
    """Return REPORT.md's text: every section's lines, in order."""
    return "\n".join(line for s in sections for line in s.lines())


def write_report(out_dir: Path, sections: Sequence[Section]) -> Path:
    """Write every table's and file section's files and REPORT.md (`render`) into `out_dir`;
    return REPORT.md's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for section in sections:
        if isinstance(section, Table | TextFile | CsvFile):
            section.write(out_dir)
    report = out_dir / "REPORT.md"
    report.write_text(render(sections))
    return report
