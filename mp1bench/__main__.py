"""Entry for `python -m mp1bench`."""

from mp1bench.cli import main

raise SystemExit(main())
