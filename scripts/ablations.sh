#!/usr/bin/env bash
# The ablations' training runs (seed 0 first), in the order that settles the paper's claims
# soonest: dispersive loss off, the flow ratio's shares, the CFG form, then the number of demos.
# One sweep call per (group, task, method), so a second worker started beside the first takes
# the next run; run locks keep two workers off one run. Re-entrant: finished runs are skipped,
# a stopped run resumes from its checkpoint.
#
#   scripts/ablations.sh [PROFILE] [SEEDS]      e.g. scripts/ablations.sh cpu "0"
#
# MP1BENCH_RESULTS / MP1BENCH_DATA choose where records, weights and demos go.
set -uo pipefail
cd "$(dirname "$0")/.."
PROFILE=${1:-cpu}
SEEDS=${2:-"0 1 2"}
PY=${PYTHON:-.venv/bin/python}
tasks_of() {  # group: its tasks, as the experiment file lists them
  "$PY" - "$1" <<'PYEOF'
import sys
from mp1bench.grid import load_experiment
group = next(g for g in load_experiment("ablations")["grid"] if g["name"] == sys.argv[1])
print(" ".join(group["tasks"]))
PYEOF
}
for seed in $SEEDS; do
  for spec in "dispersive:mp1" "flow_ratio:mp1" "cfg_form:mp1" "demos:mp1 flowpolicy"; do
    group=${spec%%:*}
    for task in $(tasks_of "$group"); do for method in ${spec#*:}; do
      echo "== $(date -u +%FT%TZ) $group $method $task s$seed"
      "$PY" -m mp1bench sweep ablations --profile "$PROFILE" --groups "$group" \
        --methods "$method" --tasks "$task" --seeds "$seed" --jobs 1 \
        || { rc=$?; echo "== $group $method $task s$seed: sweep exited $rc"; [ "$rc" = 3 ] && exit 3; }
    done; done
  done
done
echo "== $(date -u +%FT%TZ) ablations pass finished"
