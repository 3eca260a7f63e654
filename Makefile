# The two quick-start commands (README): `make demo` and `make test`. Both set up .venv first.
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
# Every package of ours (a top-level directory with an __init__.py) and the benchmarks; the
# tests are pytest's to run. dialect/generated is excluded in pyproject.toml (mavgen's output).
PACKAGES := $(filter-out tests,$(patsubst %/__init__.py,%,$(wildcard */__init__.py))) bench
# Bytecode of what an autopilot process imports, written even under PYTHONDONTWRITEBYTECODE:
# compiling the generated dialect (1.9 MB of source) at every start costs an autopilot about
# 1.5 s and 70 MB (bench/bench_autopilot.py). A stale .pyc is never used (Python checks mtime).
BYTECODE = $(BIN)/python -m compileall -q dialect autopilot flightcore

.PHONY: setup compile demo test lint regress clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip==26.3
	# pymavlink from its sdist: the wheel lacks the C headers mavgen --lang=C copies.
	$(BIN)/pip install -q -c constraints.txt --no-binary pymavlink -e '.[dev]'
	$(BIN)/python -m autopilot.compile_estimator
	$(BIN)/python -m design.compile_sim
	$(BYTECODE)
	touch $(STAMP)

setup: $(STAMP)

# The estimator's and the learned-model simulator's numba kernels into their on-disk caches (about
# a second when already there; after an edit of the kernels, tens of seconds) and the autopilot's
# bytecode, so no autopilot and no design run compiles at start.
compile: $(STAMP)
	$(BIN)/python -m autopilot.compile_estimator
	$(BIN)/python -m design.compile_sim
	$(BYTECODE)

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
