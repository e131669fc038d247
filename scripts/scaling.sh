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
CURVES="assembly stick-pull push-wall push"
ADROIT="adroit-hammer adroit-door"
phase() {  # methods tasks seeds
  for seed in $3; do for task in $2; do for method in $1; do
    echo "== $(date -u +%FT%TZ) $method $task s$seed"
    "$PY" -m mp1bench sweep scaling --profile "$PROFILE" --methods "$method" --tasks "$task" \
      --seeds "$seed" --jobs 1 \
      || { rc=$?; echo "== $method $task s$seed: sweep exited $rc"; [ "$rc" = 3 ] && exit 3; }
  done; done; done
}
phase "mp1 dp3" "$CURVES" 0
phase "mp1 dp3" "$ADROIT" 0
phase "flowpolicy" "$CURVES" 0
phase "mp1 dp3 flowpolicy" "$CURVES" "1 2"
phase "mp1 dp3" "$ADROIT" "1 2"
echo "== $(date -u +%FT%TZ) scaling pass finished"
