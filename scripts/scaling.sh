#!/usr/bin/env bash
# The scaling experiment's compute, in the order that answers its question soonest: MP1 and
# DP3 on the paper's four curve tasks (seed 0), then on Adroit hammer and door, then
# FlowPolicy, then seeds 1 and 2. One run per sweep call, so a second worker started beside
# the first (a second core) takes the next run; run locks keep two workers off one run.
# Re-entrant: finished runs are skipped, a stopped run resumes from its checkpoint.
#
#   scripts/scaling.sh [PROFILE]        e.g. scripts/scaling.sh cpu
#
# MP1BENCH_RESULTS / MP1BENCH_DATA choose where records, weights and demos go.
set -uo pipefail
cd "$(dirname "$0")/.."
PROFILE=${1:-cpu}
PY=${PYTHON:-.venv/bin/python}
tasks() {  # a group's tasks in the scaling experiment file, in its order
  "$PY" -c "from mp1bench.grid import load_experiment
print(' '.join(next(g['tasks'] for g in load_experiment('scaling')['grid'] if g['name'] == '$1')))"
}
source scripts/_phase.sh  # the cd above: the working folder is the project root
CURVES=$(tasks curves) || exit 2  # a group the experiment file lacks: stop here
ADROIT=$(tasks adroit) || exit 2
phase scaling "mp1 dp3" "$CURVES" 0
phase scaling "mp1 dp3" "$ADROIT" 0
phase scaling "flowpolicy" "$CURVES" 0
phase scaling "mp1 dp3 flowpolicy" "$CURVES" "1 2"
phase scaling "mp1 dp3" "$ADROIT" "1 2"
echo "== $(date -u +%FT%TZ) scaling pass finished"
