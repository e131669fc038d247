"""The ablations report: the paper's trained ablations (dispersive loss, flow ratio, number of
demos, CFG form) and the inference-only NFE / DDIM sweeps, each beside what the paper says,
with paired differences over tasks (a Student-t interval and a probability of improvement)
and a summary that says, per claim, whether the runs support it, contradict it or cannot
settle it. Only the experiment's own tables: no Table 1, no inference table.

Which comparisons it makes is the experiment file's ([[analysis.comparisons]]); what the
paper claims of each is packaged data (mp1bench/paper_data/claims.toml)."""

from mp1bench.report.ablations.compare import Comparison, compare
from mp1bench.report.ablations.flow import flow_collapse, flow_reading
from mp1bench.report.ablations.plan import comparisons, declared
from mp1bench.report.ablations.report import ablations_sections, summary_items
from mp1bench.report.ablations.tables import comparison_table, per_task_difference

__all__ = [
    "Comparison",
    "ablations_sections",
    "compare",
    "comparison_table",
    "comparisons",
    "declared",
    "flow_collapse",
    "flow_reading",
    "per_task_difference",
    "summary_items",
]
