#!/usr/bin/env bash
# Rebuild every committed report from the committed run records alone (git's index, not the
# working tree: a campaign's part-way or uncommitted runs stay out), then the README's
# results block. The reports are written in place; `git diff results/` shows what changed.
#
#   scripts/rebuild_reports.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
git ls-files -z results/records results/latency \
  | git checkout-index --prefix="$scratch/" --stdin -z
report() {  # EXPERIMENT PROFILE OUT [--seeds ...]
  "$PY" -m mp1bench report "$1" --profile "$2" --results "$scratch/results" --out "$3" "${@:4}"
}
report table1 cpu results/table1_cpu --seeds 0
report table1 cpu-long results/table1_cpu-long --seeds 0
report scaling cpu results/scaling_cpu
report ablations cpu results/ablations_cpu --seeds 0
"$PY" scripts/readme_results.py
