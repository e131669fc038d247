"""The records layer under train, runner and report: typed, versioned records of a run
(`schema`), one reader and writer of a run's records folder (`run`), the per-run scoring
protocols (`protocols`) and the run lock (`lock`). It imports none of train, runner or
report: train writes through it, report and runner read through it."""

from mp1bench.records.run import RunRecords, check_name, clean_temporaries
from mp1bench.records.schema import SCHEMA, Evaluation, Summary

__all__ = ["SCHEMA", "Evaluation", "RunRecords", "Summary", "check_name", "clean_temporaries"]
