# Set-up and the two user-facing jobs. Everything installs into .venv.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: setup test demo docs results-check wheel-check lint bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml Makefile
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	# torch first, pinned: the local CPU wheel. Anything else pulls a multi-GB CUDA build.
	$(BIN)/python -m pip install torch==2.13.0
	$(BIN)/python -m pip install -e '.[rl,test,cluster,docs]'
	touch $(STAMP)

test: setup
	$(BIN)/ruff check smgym tests benchmarks baselines docs examples
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n 2

demo: setup
	MPLBACKEND=Agg $(BIN)/smgym run paper-6r --json benchmarks/results/paper-6r.json --plot benchmarks/results/paper-6r.png --gif benchmarks/results/paper-6r.gif
	MPLBACKEND=Agg $(BIN)/smgym run paper-puma560 --json benchmarks/results/paper-puma560.json --plot benchmarks/results/paper-puma560.png --gif benchmarks/results/paper-puma560.gif
	MPLBACKEND=Agg $(BIN)/smgym bench benchmarks/specs/quick.toml --out benchmarks/results/bench-quick --overwrite

bench: setup
	$(BIN)/python benchmarks/supervisor_speed.py
	$(BIN)/python benchmarks/env_speed.py
	$(BIN)/python benchmarks/backend_agreement.py
	$(BIN)/python benchmarks/filter_speed.py
	$(BIN)/python benchmarks/adversarial.py
	$(BIN)/python benchmarks/yielding.py
	MPLBACKEND=Agg $(BIN)/smgym bench benchmarks/specs/paper.toml --out benchmarks/results/bench-paper --resume
	MPLBACKEND=Agg $(BIN)/smgym bench benchmarks/specs/full.toml --out benchmarks/results/bench-full --resume --readme docs/benchmarks.md

# the manual: docs/_build/html/index.html; every warning is an error
docs: setup
	rm -rf docs/_build docs/generated docs/examples docs/sg_execution_times.rst
	MPLBACKEND=Agg $(BIN)/python -m sphinx -W --keep-going -b html docs docs/_build/html

# the committed results made from a revision older than the last change to the code they measure
results-check: setup
	$(BIN)/python benchmarks/results_check.py

# the wheel and the sdist built and checked, the wheel installed in a fresh venv away from the checkout, smoke-tested
WHEEL_TMP := $(shell mktemp -d -u /tmp/smgym-wheel.XXXXXX)
wheel-check: setup
	$(BIN)/python -m build --outdir $(WHEEL_TMP)/dist .
	$(BIN)/python -m twine check --strict $(WHEEL_TMP)/dist/*
	$(PY) -m venv $(WHEEL_TMP)/venv
	$(WHEEL_TMP)/venv/bin/python -m pip install -q $(WHEEL_TMP)/dist/*.whl
	cp examples/xarm6-reach.toml .ci/wheel_smoke.py $(WHEEL_TMP)/
	cd $(WHEEL_TMP) && MPLBACKEND=Agg venv/bin/python wheel_smoke.py xarm6-reach.toml
	rm -rf $(WHEEL_TMP)

lint: setup
	$(BIN)/ruff check smgym tests benchmarks baselines docs examples

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache docs/_build docs/generated docs/examples docs/sg_execution_times.rst
