# mp1bench: `make demo` runs the main job on the small embedded profile, `make test` the tests.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv test lint demo bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	$(VENV)/bin/pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .

demo: $(STAMP)
	$(VENV)/bin/mp1bench train mp1 door-open --seed 0 --profile cpu

bench: $(STAMP)
	$(PY) benchmarks/train_step.py
	$(PY) benchmarks/obs_pipeline.py

clean:
	rm -rf $(VENV) build *.egg-info
