# mp1bench: `make demo` runs the main job on the small embedded profile, `make test` the tests.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

PROFILE ?= cpu
EXECUTOR ?= local
JOBS ?= 1
SEEDS ?=
SEED_ARGS := $(if $(SEEDS),--seeds $(SEEDS))
# GPUs per Slurm run (empty: the profile's, 1 at paper and released); DRY_RUN=1 only shows
# what would run (jobs, resources, time limit, cost) and builds no report
GPUS ?=
DRY_RUN ?=
# Slurm options passed on to the sweep, e.g. SLURM_ARGS="--partition gpu --slurm-extra account=lab"
SLURM_ARGS ?=
SWEEP_ARGS := $(SEED_ARGS) $(if $(GPUS),--gpus $(GPUS)) $(if $(DRY_RUN),--dry-run) $(SLURM_ARGS)

.PHONY: venv test test-fast lint demo bench bench-train bench-run-cost gpu-check clean reports table1 ablations ablations-sweep curves scaling scaling-sweep

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# the test files spread over the cores (pytest-xdist; a file's tests stay on one worker)
PYTEST_PARALLEL ?= -n auto --maxprocesses 4 --dist loadfile

test: $(STAMP)
	$(VENV)/bin/pytest -q $(PYTEST_PARALLEL)

test-fast: $(STAMP)
	$(VENV)/bin/pytest -q $(PYTEST_PARALLEL) tests/unit

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# The main job: MP1 trained from scratch on door-open at the cpu profile into results/demo/
# (git ignores it; the committed records stay as they are), its weights re-evaluated at NFE 2,
# loaded and run for one episode; then the `mini` experiment (4 methods x door-open,
# button-press, seed 0: committed records, or trained two at a time) and its report.
DEMO_RUN := 4e21296a5cc3
demo: $(STAMP)
	$(VENV)/bin/mp1bench train mp1 door-open --profile cpu --seed 0 --results results/demo
	$(VENV)/bin/mp1bench eval $(DEMO_RUN) --results results/demo --episodes 5 nfe=2
	$(VENV)/bin/python examples/act.py results/demo/runs/$(DEMO_RUN)
	$(VENV)/bin/mp1bench sweep mini --jobs 2
	$(VENV)/bin/mp1bench report mini

table1 curves: $(STAMP)
	$(VENV)/bin/mp1bench sweep $@ --profile $(PROFILE) --executor $(EXECUTOR) --jobs $(JOBS) $(SWEEP_ARGS)
	$(if $(DRY_RUN),,$(if $(filter slurm,$(EXECUTOR)),@echo "submitted: the runs train on the cluster; follow them with 'mp1bench status $@ --profile $(PROFILE)' and once they are done build the report with 'mp1bench report $@ --profile $(PROFILE) $(SEED_ARGS) --out results/$@_$(PROFILE)'",$(VENV)/bin/mp1bench report $@ --profile $(PROFILE) $(SEED_ARGS) --out results/$@_$(PROFILE)))

# The ablations report from the records there are (committed or not), training nothing: seed 0
# unless SEEDS says otherwise (the committed cpu report is seed 0's; its 210 runs of three seeds
# are about 22 single-thread hours). `make ablations-sweep` trains what it lacks.
ablations: $(STAMP)
	$(VENV)/bin/mp1bench report ablations --profile $(PROFILE) --seeds $(or $(SEEDS),0) --out results/ablations_$(PROFILE)

# The scaling experiment (the cpu profile trained 15x longer, ~42 single-thread hours for its 48 runs):
# `make scaling` builds its report from the records there are (committed or not), training
# nothing; `make scaling-sweep` runs what is left, in the order that answers it soonest
# (scripts/scaling.sh; start it twice for two workers), then the report.
scaling: $(STAMP)
	$(VENV)/bin/mp1bench report scaling --profile cpu --out results/scaling_cpu

scaling-sweep: $(STAMP)
	PYTHON=$(PY) scripts/scaling.sh cpu
	$(VENV)/bin/mp1bench report scaling --profile cpu --out results/scaling_cpu

# The ablations' training runs in the order that settles the paper's claims soonest (dispersive
# loss, flow ratio, CFG form, demos; scripts/ablations.sh, start it twice for two workers), then
# the report.
ablations-sweep: $(STAMP)
ifdef DRY_RUN
	$(VENV)/bin/mp1bench sweep ablations --profile $(PROFILE) $(SWEEP_ARGS)
else
	PYTHON=$(PY) scripts/ablations.sh $(PROFILE) "$(or $(SEEDS),0 1 2)"
	$(VENV)/bin/mp1bench report ablations --profile $(PROFILE) $(SEED_ARGS) --out results/ablations_$(PROFILE)
endif

# Every committed report rebuilt from the committed run records alone (a running campaign's
# uncommitted runs stay out), then the README's results block: `git diff results/` shows what
# a change to the report code changed.
reports: $(STAMP)
	PYTHON=$(PY) scripts/rebuild_reports.sh

bench: bench-train
	$(PY) benchmarks/latency.py
	$(PY) benchmarks/latency.py
	$(PY) benchmarks/obs_pipeline.py
	$(PY) benchmarks/fast_path.py
	$(PY) benchmarks/train_profile.py

# One optimiser step of each method at the cpu profile's size, this code against the commit
# before the training fast paths, interleaved; and the training CPU-seconds of short MP1 and
# DP3 runs, old against new. Writes results/train_step_cpu.md.
bench-train: $(STAMP)
	$(PY) benchmarks/train_step.py

# Run cost against a starting commit (BASELINE=<git revision>), on the weights of the finished
# cpu-profile door-open runs under results/ (run `make demo` first).
BASELINE ?= HEAD~1
bench-run-cost: $(STAMP)
	$(PY) benchmarks/run_cost.py --baseline $(BASELINE) --weights results --whole mp1 dp3

# On a GPU node, in under 10 minutes: the CUDA tests, a paper-size latency table (saved where
# the sweep's cost model reads it), 300 paper-profile training steps per method in fp32, tf32
# and bf16, an EGL render; one Markdown file. Without CUDA: what it can, and what it skipped.
gpu-check: $(STAMP)
	$(PY) benchmarks/gpu_check.py --out results/reports/gpu_check.md

clean:
	rm -rf $(VENV) build *.egg-info
