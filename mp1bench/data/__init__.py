"""Demonstration data: the zarr episode store (DP3's layout), windowed sampling, demo generation."""
