"""The scaling report: success against training steps and training seconds, per task and
method, from every evaluation a run has recorded so far (a run still training, or stopped, is
drawn as far as its evaluations go and marked part-way), with success at fixed step budgets and
the first evaluated step at which the reference method reaches each other method. The budgets
and the shorter budget it answers against are the experiment file's ([analysis])."""

from mp1bench.report.scaling.answer import summary_paragraphs
from mp1bench.report.scaling.declared import Declared, Early
from mp1bench.report.scaling.points import curves, eval_points, training_clock
from mp1bench.report.scaling.report import scaling_sections
from mp1bench.report.scaling.tables import (
    budget_table,
    headline_table,
    progress_table,
    reach_table,
)

__all__ = [
    "Declared",
    "Early",
    "budget_table",
    "curves",
    "eval_points",
    "headline_table",
    "progress_table",
    "reach_table",
    "scaling_sections",
    "summary_paragraphs",
    "training_clock",
]
