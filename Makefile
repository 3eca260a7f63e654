# The two quick-start commands (README): `make demo` and `make test`. Both set up .venv first.
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: setup compile demo test lint regress clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip==26.3
	# pymavlink from its sdist: the wheel lacks the C headers mavgen --lang=C copies.
	$(BIN)/pip install -q -c constraints.txt --no-binary pymavlink -e '.[dev]'
	$(BIN)/python -m autopilot.estimation
	touch $(STAMP)

setup: $(STAMP)

# The estimator's numba kernels into their on-disk cache (about a second when already there; after
# an edit of autopilot/estimation/kernels.py, tens of seconds), so no autopilot compiles at start.
compile: $(STAMP)
	$(BIN)/python -m autopilot.estimation

demo: $(STAMP)
	$(BIN)/ultraswarm demo

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy autopilot/estimation autopilot/control autopilot/guidance autopilot/params.py \
		autopilot/modes.py autopilot/commander_api.py autopilot/hal

test: lint compile
	$(BIN)/pytest

regress: $(STAMP)
	$(BIN)/ultraswarm regress

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
