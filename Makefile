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
	@echo "make model              re-train the shipped models (one per simulated skin) from testbeds"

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

# The shipped models, reproduced: one per simulated skin the demo streams (finger n of
# `seaskin-sim --serial SK-0001` is skin SK-0001, SK-0001.1, SK-0001.2), each from 1000
# testbed loads of that skin (seed 7), the dataset (40 equilibrated hold samples a load)
# and training split by trial, one after the other; the card names the skin's serial
# (read from the log's SKIN_ID frames). Then `seaskin-host models check` over models/.
# e.g. make model MODEL_SKINS=SK-0042:sk-0042-cnn MODEL_LOADS=400 MODEL_DIR=build/models
MODEL_SKINS ?= SK-0001:seed7-cnn SK-0001.1:sk-0001.1-cnn SK-0001.2:sk-0001.2-cnn
MODEL_LOADS ?= 1000
MODEL_DIR ?= models
model: $(VENV)/.installed
	@set -e; for pair in $(MODEL_SKINS); do \
	    serial=$${pair%%:*}; name=$${pair#*:}; work=build/model-$$serial; \
	    echo "== $$name: skin $$serial -> $$work"; \
	    $(BIN)/seaskin-sim testbed --out $$work/testbed --loads $(MODEL_LOADS) --seed 7 \
	        --serial $$serial --no-progress; \
	    $(BIN)/seaskin-host dataset build --taxels $$work/testbed/taxels.blf \
	        --reference $$work/testbed/reference.csv --out $$work/dataset --plot; \
	    $(BIN)/seaskin-host train --data $$work/dataset --out $(MODEL_DIR)/$$name --name $$name; \
	    $(BIN)/seaskin-host evaluate --model $(MODEL_DIR)/$$name --data $$work/dataset \
	        --plots $$work/eval; \
	done
	$(BIN)/seaskin-host models check --folder $(MODEL_DIR)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
