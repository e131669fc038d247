#!/usr/bin/env bash
# The Table-1 campaign at a profile, one task at a time (all four methods of a task before the
# next task, so that a partial campaign has whole rows), easy tasks first, Adroit last.
# Re-entrant: finished runs are skipped, a killed run resumes from its checkpoint. A sweep
# stopped by a signal (exit 3) stops the campaign; any other failure goes on to the next task.
#
#   scripts/campaign.sh [PROFILE] [SEEDS] [JOBS]     e.g. scripts/campaign.sh cpu 0 1
#
# REVERSE=1 walks the same tasks from the other end: a second worker on a second core (run
# locks keep the two from ever running the same run; they meet in the middle).
#
# MP1BENCH_RESULTS / MP1BENCH_DATA choose where records, weights and demos go (default
# ./results and ./data). Records land in <results>/records/ (commit them), weights in
# <results>/runs/ (never committed).
set -uo pipefail
cd "$(dirname "$0")/.."
PROFILE=${1:-cpu}
SEEDS=${2:-0}
JOBS=${3:-1}
PY=${PYTHON:-.venv/bin/python}
TASKS=$("$PY" -c "
from mp1bench import registry
order = {'easy': 0, 'medium': 1, 'hard': 2, 'very_hard': 3, 'adroit': 4}
rows = [s.task_info(t) for s in registry.all_suites().values() for t in s.task_names()]
rows = sorted((r for r in rows if r.in_table1), key=lambda r: (order.get(r.difficulty, 9), r.name))
print(' '.join(r.name for r in (rows[::-1] if '${REVERSE:-0}' == '1' else rows)))")
for task in $TASKS; do
  echo "== $(date -u +%FT%TZ) $task"
  "$PY" -m mp1bench sweep table1 --profile "$PROFILE" --seeds "$SEEDS" --tasks "$task" \
    --jobs "$JOBS" || { rc=$?; echo "== $task: sweep exited $rc"; [ "$rc" = 3 ] && exit 3; }
done
echo "== $(date -u +%FT%TZ) campaign pass finished"
