"""The records layer under train, runner and report: typed, versioned records of a run
(`schema`), `RunRecords`, the one reader and writer of every file of a run's folders (`run`,
`folder`, `state`), the one format of final weights (`weights`), the per-run scoring
protocols (`protocols`) and the run lock (`lock`). It imports none of train, runner or
report: train writes through it, report and runner read through it."""

from mp1bench.records.folder import clean_temporaries
from mp1bench.records.run import RunRecords, check_name, finished_runs
from mp1bench.records.schema import SCHEMA, Evaluation, Summary

__all__ = [
    "SCHEMA",
    "Evaluation",
    "RunRecords",
    "Summary",
    "check_name",
    "clean_temporaries",
    "finished_runs",
]
