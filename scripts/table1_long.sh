#!/usr/bin/env bash
# The Table-1 campaign at the cpu-long profile (10,080 steps), in tiers: MP1 and DP3 on the
# 34 Meta-World tasks, then FlowPolicy and Simple DP3 on them, then the three Adroit tasks for
# all four methods. One run per sweep call, so a second worker started beside the first (a
# second core) takes the next run; run locks keep two workers off one run. Re-entrant:
# finished runs are skipped, a stopped run resumes from its checkpoint, and on a new machine
# only runs without a committed record are trained.
#
#   scripts/table1_long.sh [SEEDS] [PROFILE]     e.g. scripts/table1_long.sh 0 cpu-long
#
# MP1BENCH_RESULTS / MP1BENCH_DATA choose where records, weights and demos go.
set -uo pipefail
cd "$(dirname "$0")/.."
SEEDS=${1:-0}
PROFILE=${2:-cpu-long}
PY=${PYTHON:-.venv/bin/python}
tasks() {  # a suite's Table-1 tasks, in the paper's order
  "$PY" -c "from mp1bench import registry; s = registry.all_suites()['$1']
print(' '.join(t for t in s.task_names() if s.task_info(t).in_table1))"
}
source scripts/_phase.sh  # the cd above: the working folder is the project root
METAWORLD=$(tasks metaworld)
ADROIT=$(tasks adroit)
phase table1 "mp1 dp3" "$METAWORLD" "$SEEDS"
phase table1 "flowpolicy simple_dp3" "$METAWORLD" "$SEEDS"
phase table1 "mp1 dp3 flowpolicy simple_dp3" "$ADROIT" "$SEEDS"
echo "== $(date -u +%FT%TZ) table1 $PROFILE pass finished"
