# The two quick-start commands (README): `make demo` and `make test`. Both set up .venv first.
PY      ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed

.PHONY: setup demo test lint regress clean

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip==26.3
	# pymavlink from its sdist: the wheel lacks the C headers mavgen --lang=C copies.
	$(BIN)/pip install -q -c constraints.txt --no-binary pymavlink -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/ultraswarm demo

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy autopilot/estimation autopilot/control autopilot/guidance autopilot/params.py \
		autopilot/commander autopilot/commander_api.py autopilot/failsafe.py autopilot/hal \
		flightcore

test: lint
	$(BIN)/pytest

regress: $(STAMP)
	$(BIN)/ultraswarm regress

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
