# The two quick-start commands (README): `make demo` and `make test`. Both set up .venv first.
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
# Every package of ours (a top-level directory with an __init__.py) and the benchmarks; the
# tests are pytest's to run. dialect/generated is excluded in pyproject.toml (mavgen's output).
PACKAGES := $(filter-out tests,$(patsubst %/__init__.py,%,$(wildcard */__init__.py))) bench

.PHONY: setup compile demo test lint regress clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip==26.3
	# pymavlink from its sdist: the wheel lacks the C headers mavgen --lang=C copies.
	$(BIN)/pip install -q -c constraints.txt --no-binary pymavlink -e '.[dev]'
	$(BIN)/python -m autopilot.compile_estimator
	touch $(STAMP)

setup: $(STAMP)

# The estimator's numba kernels into their on-disk cache (about a second when already there; after
# an edit of autopilot/estimation/kernels.py, tens of seconds), so no autopilot compiles at start.
compile: $(STAMP)
	$(BIN)/python -m autopilot.compile_estimator

demo: $(STAMP)
	$(BIN)/ultraswarm demo

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy $(PACKAGES)

test: lint compile
	$(BIN)/pytest

regress: $(STAMP)
	$(BIN)/ultraswarm regress

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
