"""Where the project is: the default results and demo roots are found from the mp1bench checkout
a command runs in (as git finds its repository), so a command started in a subfolder, or
anywhere with an editable install, reads and writes the project's own `results/` and `data/`."""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

MARKER = 'name = "mp1bench"'  # the line of pyproject.toml that says a folder is the project


def _is_project(folder: Path) -> bool:
    try:
        return MARKER in (folder / "pyproject.toml").read_text()
    except OSError:
        return False


@cache
def _project_of(cwd: Path) -> Path | None:
    for folder in (cwd, *cwd.parents):
        if _is_project(folder):
            return folder
    checkout = Path(__file__).resolve().parents[1]  # an editable install: the package's checkout
    return checkout if _is_project(checkout) else None


def project_root() -> Path | None:
    """Return the mp1bench checkout at or above the working directory, else the checkout this
    package runs from (an editable install), else None (an installed wheel, run elsewhere)."""
    return _project_of(Path.cwd().resolve())


def default_root(name: str, env: str, root: str | Path | None = None) -> Path:
    """Return `root` if given, else $`env` if set, else <project>/`name` (./`name` outside a
    project). Raises UserError when that path is a file, not a folder."""
    if root is not None:
        path = Path(root)
    elif os.environ.get(env):
        path = Path(os.environ[env])
    else:
        project = project_root()
        path = project / name if project is not None else Path(name)
    if path.exists() and not path.is_dir():
        from mp1bench.errors import UserError

        raise UserError(f"{path} is a file, not a folder: give a folder for the {name} root")
    return path
