# seaskin: two commands set everything up on a fresh machine.
#   make demo   simulated gripper -> gateway -> Zenoh/MAVLink -> dashboard (no hardware)
#   make test   lint + the test suite (what CI runs)
# Each bootstraps .venv (and the Debian packages the tests need) on first use.

PYTHON  ?= python3.11
VENV    ?= .venv
BIN     := $(VENV)/bin
DURATION ?= 0
PYTEST_ARGS ?=

.PHONY: demo test test-slow lint bench model venv debian clean help

help:
	@echo "make demo [DURATION=s]  run the simulated gripper, gateway and dashboard"
	@echo "make test               lint, then the test suite (not the slow one)"
	@echo "make test-slow          the slow suites (soak, full-size training)"
	@echo "make lint               ruff + mypy"
	@echo "make bench              gateway benchmarks (figures printed)"
	@echo "make model              re-train the shipped models/seed7-cnn from a simulated testbed"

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
	$(BIN)/seaskin-gateway bench $(BENCH_ARGS)

# The shipped model, reproduced: 1000 simulated testbed loads (seed 7, default skin),
# the dataset (40 equilibrated hold samples a load), training split by trial.
MODEL_WORK ?= build/model-seed7
model: $(VENV)/.installed
	$(BIN)/seaskin-sim testbed --out $(MODEL_WORK)/testbed --loads 1000 --seed 7 --no-progress
	$(BIN)/seaskin-host dataset build --taxels $(MODEL_WORK)/testbed/taxels.blf \
	    --reference $(MODEL_WORK)/testbed/reference.csv --out $(MODEL_WORK)/dataset --plot
	$(BIN)/seaskin-host train --data $(MODEL_WORK)/dataset --out models/seed7-cnn --name seed7-cnn
	$(BIN)/seaskin-host evaluate --model models/seed7-cnn --data $(MODEL_WORK)/dataset \
	    --plots $(MODEL_WORK)/eval

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
