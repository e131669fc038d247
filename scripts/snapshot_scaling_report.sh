#!/usr/bin/env bash
# Commit-ready scaling report while its runs are still training: stage the records as they are
# now, build the report from exactly what is staged (a run appending an evaluation meanwhile
# cannot make the committed report disagree with the committed records), and rewrite the
# README's results block from the reports.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
ids=$("$PY" -c "
from pathlib import Path
from mp1bench.grid import expand
print(' '.join(j.spec.run_id for j in expand('scaling', profile='cpu').jobs
               if Path('results/records', j.spec.run_id).exists()))")
for id in $ids; do git add "results/records/$id"; done
snap=$(mktemp -d)
trap 'rm -rf "$snap"' EXIT
git ls-files -z results/records | xargs -0 git checkout-index --prefix="$snap/" --
cp -r results/latency "$snap/results/latency"
"$PY" -m mp1bench report scaling --profile cpu --results "$snap/results" --out results/scaling_cpu
"$PY" scripts/readme_results.py
