"""Environments: the task-suite interface and point-cloud utilities."""
