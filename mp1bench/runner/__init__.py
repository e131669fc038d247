"""Running an experiment's grid: run states (`status`), executors (local, Slurm), the cost
model. The grid itself (experiment files -> jobs) is `mp1bench.grid`, re-exported here."""

from mp1bench.grid import (
    EXPERIMENTS,
    Expansion,
    Job,
    MissingCell,
    check_experiment,
    expand,
    experiment_names,
    load_experiment,
    runtime_variants,
)

__all__ = [
    "EXPERIMENTS",
    "Expansion",
    "Job",
    "MissingCell",
    "check_experiment",
    "expand",
    "experiment_names",
    "load_experiment",
    "runtime_variants",
]
