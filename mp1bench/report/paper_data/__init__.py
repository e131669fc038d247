"""Packaged data: the paper's numbers (paper.csv) and its Table-1 layout (layout.toml)."""
