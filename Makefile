# seaskin: two commands set everything up on a fresh machine.
#   make demo   simulated gripper -> gateway -> Zenoh/MAVLink -> dashboard (no hardware)
#   make test   lint + the test suite (what CI runs)
# Each bootstraps .venv (and the Debian packages the tests need) on first use.

PYTHON  ?= python3.11
VENV    ?= .venv
BIN     := $(VENV)/bin
DURATION ?= 0
PYTEST_ARGS ?=

.PHONY: demo test test-slow lint bench venv debian clean help

help:
	@echo "make demo [DURATION=s]  run the simulated gripper, gateway and dashboard"
	@echo "make test               lint, then the test suite (not the slow one)"
	@echo "make test-slow          the slow suites (soak, full-size training)"
	@echo "make lint               ruff + mypy"
	@echo "make bench              gateway benchmarks (figures printed)"

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# The editable install of every extra; re-run when the dependency list changes.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $@

$(VENV)/.debian: deploy/bootstrap-debian.sh
	bash deploy/bootstrap-debian.sh
	@mkdir -p $(VENV) && touch $@

venv: $(VENV)/.installed

debian: $(VENV)/.debian

lint: $(VENV)/.installed
	$(BIN)/ruff check .
	$(BIN)/mypy

test: $(VENV)/.installed $(VENV)/.debian lint
	$(BIN)/python -m pytest -m "not slow" $(PYTEST_ARGS)

test-slow: $(VENV)/.installed $(VENV)/.debian
	$(BIN)/python -m pytest -m slow $(PYTEST_ARGS)

demo: $(VENV)/.installed
	$(BIN)/seaskin-host demo --duration $(DURATION)

bench: $(VENV)/.installed
	$(BIN)/seaskin-gateway bench

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
