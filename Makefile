# seaskin: two commands set everything up on a fresh machine.
#   make demo   simulated gripper -> gateway -> Zenoh/MAVLink -> dashboard (no hardware)
#   make test   lint + the test suite (what CI runs)
# Each bootstraps .venv (and the Debian packages the tests need) on first use.

PYTHON  ?= python3.11
VENV    ?= .venv
BIN     := $(VENV)/bin
DURATION ?= 0
# grip: grasps that slip, with the gateway's assist squeezing the simulated gripper;
# dive: a whole dive (descent, grasps at depth, ascent)
SCENARIO ?= grip
PYTEST_ARGS ?=
# make test: the suite on TEST_WORKERS processes (pytest-xdist; most tests wait on real
# processes, not on the CPU), then the tests marked `serial` (a wall-clock bound) alone
TEST_WORKERS ?= 2

.PHONY: demo test test-slow lint bench bench-foxglove bench-grip model model-ood model-patterns spread-run model-generic bench-dive venv debian clean help

help:
	@echo "make demo [DURATION=s] [SCENARIO=grip|dive]  simulated gripper, gateway, dashboard"
	@echo "make test               lint, then the test suite (not the slow one)"
	@echo "make test-slow          the slow suites (soak, full-size training)"
	@echo "make lint               ruff + mypy"
	@echo "make bench              gateway benchmarks (figures printed)"
	@echo "make bench-foxglove     the live Foxglove server at 3 fingers x 500 Hz (CPU, kept up)"
	@echo "make model              re-train the shipped models (one per simulated skin): testbed + contact-spread run"
	@echo "make model-ood          refit only the shipped cards' OOD detectors (the model's dataset, no torch)"
	@echo "make model-patterns     refit only the shipped cards' baseline patterns (taxel_drift; no torch)"
	@echo "make model-generic      a generic model across simulated skins; short fits on unseen ones"
	@echo "make bench-dive         the dive accuracy benchmark (3 skins, each its own model)"
	@echo "make bench-grip         the slip detector on 300 held-out simulated grasps vs the fixed-μ cone"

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
	$(BIN)/python -m pytest -m "not slow and not serial" -n $(TEST_WORKERS) $(PYTEST_ARGS) \
	  || [ $$? -eq 5 ]  # 5: PYTEST_ARGS picked none of these
	$(BIN)/python -m pytest -m "not slow and serial" $(PYTEST_ARGS) || [ $$? -eq 5 ]

# MAVProxy, a real ground station for tests/interop/test_mavproxy.py, without its GUI
# dependencies (opencv, vtk: 850 MB the console never imports); pymavlink and numpy are
# already in the venv
$(VENV)/.gcs: | $(VENV)/.installed
	$(BIN)/pip install --quiet --no-deps MAVProxy==1.8.75 pyserial==3.5
	touch $@

test-slow: $(VENV)/.installed $(VENV)/.debian $(VENV)/.gcs
	$(BIN)/python -m pytest -m slow $(PYTEST_ARGS)

demo: $(VENV)/.installed
	$(BIN)/seaskin-host demo --duration $(DURATION) --scenario $(SCENARIO)

bench: $(VENV)/.installed
	$(BIN)/seaskin-gateway bench $(BENCH_ARGS)

# seaskin-host foxglove under 3 fingers x 500 Hz (wrench+taxels+grip) with a client
# subscribed to every channel: its CPU per wall second, and what the client received
bench-foxglove: $(VENV)/.installed
	$(BIN)/python -m seaskin_host.foxglove.bench $(BENCH_ARGS)

# The shipped models, reproduced: one per simulated skin the demo streams (finger n of
# `seaskin-sim --serial SK-0001` is skin SK-0001, SK-0001.1, SK-0001.2), each from 1000
# testbed loads of that skin (seed 7, over the working range: CAL_LOAD_SCALE below) and
# its contact-spread run (SPREAD_LOADS loads regrasped 1 mm (1 σ) off, as the gripper
# does: a CNN calibrated at one contact centre reads a dive's regrasps with per-grasp shear
# errors up to ±1 N), the datasets (40 equilibrated hold samples a load), training split
# by trial, one skin after the other; the card names the skin's serial (read from the
# log's SKIN_ID frames). Then `seaskin-host models check` over models/.
# e.g. make model MODEL_SKINS=SK-0042:sk-0042-cnn MODEL_LOADS=400 MODEL_DIR=build/models
MODEL_SKINS ?= SK-0001:seed7-cnn SK-0001.1:sk-0001.1-cnn SK-0001.2:sk-0001.2-cnn
MODEL_LOADS ?= 1000
MODEL_DIR ?= models
# The calibration's load range, for `model`, `model-ood` and `bench-dive` (testbed and
# contact-spread run alike): the testbed's default ranges (the dissertation's: fx, fy ±5 N,
# fz 0..10 N, τz ±30 N·mm) × CAL_LOAD_SCALE. The product squeezes harder than the
# dissertation's bench: the dive's grasps draw fz 4..12 N (scenarios/grasp.py), the grip
# assist's ceiling is 12 N, and a CNN calibrated to 10 N extrapolates above it (on the dive
# benchmark fz RMSE 0.69 N above 11 N against 0.24-0.34 N below 10 N). 1.25: fz 0..12.5 N,
# fx, fy ±6.25 N, τz ±37.5 N·mm. (The gateway's 15 N overload limit stays beyond it: loads
# past 12.5 N are the OOD detector's to flag.)
CAL_LOAD_SCALE ?= 1.25
# The models' datasets subtract the gateway's own running baseline (`dataset build
# --baseline gateway`), so a model is fitted on the Ṽ the gateway feeds it: the per-load
# baseline of eq. 4.11 still holds the previous load's creep recovery, which the gateway's
# baseline takes out (docs/host-tools.md). The generic experiment (model-generic) was
# measured on per-load baselines and keeps them.
DATASET_BASELINE ?= gateway
model: $(VENV)/.installed
	@set -e; for pair in $(MODEL_SKINS); do \
	    serial=$${pair%%:*}; name=$${pair#*:}; work=build/model-$$serial; \
	    echo "== $$name: skin $$serial -> $$work"; \
	    $(BIN)/seaskin-sim testbed --out $$work/testbed --loads $(MODEL_LOADS) --seed 7 \
	        --serial $$serial --load-scale $(CAL_LOAD_SCALE) --no-progress; \
	    $(BIN)/seaskin-host dataset build --taxels $$work/testbed/taxels.blf \
	        --reference $$work/testbed/reference.csv --out $$work/dataset --plot \
	        --baseline $(DATASET_BASELINE); \
	    $(MAKE) --no-print-directory spread-run SERIAL=$$serial WORK=$$work \
	        SPREAD_LOAD_SCALE=$(CAL_LOAD_SCALE); \
	    $(BIN)/seaskin-host train --data $$work/dataset --data $$work/spread/ds \
	        --out $(MODEL_DIR)/$$name --name $$name --ood-spread $$work/spread/ds; \
	    $(BIN)/seaskin-host evaluate --model $(MODEL_DIR)/$$name --data $$work/dataset \
	        --plots $$work/eval; \
	done
	$(MAKE) --no-print-directory model-patterns
	$(BIN)/seaskin-host models check --folder $(MODEL_DIR)

# The skins' baseline patterns (the gateway's `taxel_drift` flag) into the cards of
# MODEL_SKINS, the weights kept (`make model` ends with it; alone it refits the shipped
# cards): one clean simulated dive of the demo's skins (finger n of --serial <the first
# MODEL_SKINS serial> is skin SERIAL.n, the n-th of MODEL_SKINS), 100 m at 1 m/s through
# water 25 -> 2 °C (wider than the demo's 30 m dive, 20 -> 10 °C, and its grip scenario's
# surface 20 °C), tuning seed 61; then `models patterns` for each card with its node.
# So MODEL_SKINS' serials are one simulator's fingers: S, S.1, S.2, … in that order
# (`models patterns` refuses a card whose serial is not its node's skin).
PATTERN_DIVE ?= build/model-patterns/dive
PATTERN_SERIAL := $(firstword $(subst :, ,$(firstword $(MODEL_SKINS))))
model-patterns: $(VENV)/.installed
	$(BIN)/seaskin-sim dive --out $(PATTERN_DIVE) --fingers $(words $(MODEL_SKINS)) \
	  --serial $(PATTERN_SERIAL) --depth-m 100 --descent-m-s 1 --surface-c 25 --deep-c 2 \
	  --seed 61 --no-progress
	@set -e; node=0; for pair in $(MODEL_SKINS); do \
	    $(BIN)/seaskin-host models patterns --model $(MODEL_DIR)/$${pair#*:} \
	        --dive $(PATTERN_DIVE) --node $$node; node=$$((node + 1)); \
	done

# A skin's contact-spread run for its OOD detector: SPREAD_LOADS testbed loads with the
# contact moved about as the gripper regrasps (1 mm, 1 σ; loads.csv has the centres).
SPREAD_LOADS ?= 300
SPREAD_LOAD_SCALE ?= 1
spread-run:
	@[ -f $(WORK)/spread/ds/dataset.npz ] || { \
	  $(BIN)/seaskin-sim testbed --out $(WORK)/spread/tb --loads $(SPREAD_LOADS) --seed 21 \
	      --jitter-mm 1 --serial $(SERIAL) --load-scale $(SPREAD_LOAD_SCALE) --no-progress && \
	  $(BIN)/seaskin-host dataset build --taxels $(WORK)/spread/tb/taxels.blf \
	      --reference $(WORK)/spread/tb/reference.csv --out $(WORK)/spread/ds \
	      --baseline $(DATASET_BASELINE); }

# The shipped cards' OOD detectors fitted again on each model's own dataset (as `make
# model` builds it; built here when missing), the weights kept: no torch.
model-ood: $(VENV)/.installed
	@set -e; for pair in $(MODEL_SKINS); do \
	    serial=$${pair%%:*}; name=$${pair#*:}; work=build/model-$$serial; \
	    if [ ! -f $$work/dataset/dataset.npz ]; then \
	      $(BIN)/seaskin-sim testbed --out $$work/testbed --loads $(MODEL_LOADS) --seed 7 \
	          --serial $$serial --load-scale $(CAL_LOAD_SCALE) --no-progress; \
	      $(BIN)/seaskin-host dataset build --taxels $$work/testbed/taxels.blf \
	          --reference $$work/testbed/reference.csv --out $$work/dataset \
	          --baseline $(DATASET_BASELINE); fi; \
	    $(MAKE) --no-print-directory spread-run SERIAL=$$serial WORK=$$work \
	        SPREAD_LOAD_SCALE=$(CAL_LOAD_SCALE); \
	    $(BIN)/seaskin-host train --data $$work/dataset --data $$work/spread/ds \
	        --out $(MODEL_DIR)/$$name --refit-ood --ood-spread $$work/spread/ds; \
	done
	$(BIN)/seaskin-host models check --folder $(MODEL_DIR)

# A generic model across GEN_SKINS simulated skins (GEN_LOADS testbed loads each, chamber
# conditions spread over 101-1200 kPa and 4-20 °C), then on three skins it never saw
# (UNSEEN_LOADS loads each): the generic model (one skin frame: --skin-maps), a 20-load
# fit starting from it (the testbed's designed set: the load box's 16 corners, its
# centre, 3 random), each skin's own 20-load linear matrix and a full calibration. One
# training at a time (nice). 64 skins x 75 loads cost what 16 x 300 did and do better
# on unseen tuning skins, as is and after the short fit (docs/host-tools.md).
GEN_WORK ?= build/generic
GEN_SKINS ?= 64
GEN_LOADS ?= 75
UNSEEN_LOADS ?= 300
GEN_P ?= 101.325 300 600 900 1200 101.325 450 750 1050 101.325 200 1150 101.325 500 850 1100
GEN_T ?= 20 16 10 6 4 12 18 8 5 4 14 20 8 6 12 4
UNSEEN ?= DV-0100 DV-0100.1 DV-0100.2
model-generic: $(VENV)/.installed
	@set -e; for i in $$(seq 1 $(GEN_SKINS)); do s=$$(printf GEN-%02d $$i); \
	  d=$(GEN_WORK)/$$s; [ -f $$d/ds/dataset.npz ] && continue; \
	  $(BIN)/seaskin-sim testbed --out $$d/tb --loads $(GEN_LOADS) --seed $$((99 + i)) \
	    --serial $$s --pressure-kpa $$(echo $(GEN_P) | cut -d' ' -f$$(( (i - 1) % 16 + 1 ))) \
	    --temperature-c $$(echo $(GEN_T) | cut -d' ' -f$$(( (i - 1) % 16 + 1 ))) --no-progress; \
	  $(BIN)/seaskin-host dataset build --taxels $$d/tb/taxels.blf \
	    --reference $$d/tb/reference.csv --out $$d/ds; done
	@set -e; for s in $(UNSEEN); do d=$(GEN_WORK)/$$s; [ -f $$d/ds/dataset.npz ] && continue; \
	  $(BIN)/seaskin-sim testbed --out $$d/tb --loads $(UNSEEN_LOADS) --seed 7 --serial $$s \
	    --no-progress; \
	  $(BIN)/seaskin-host dataset build --taxels $$d/tb/taxels.blf \
	    --reference $$d/tb/reference.csv --out $$d/ds; done
	@set -e; for s in $(UNSEEN); do d=$(GEN_WORK)/$$s/fit; [ -f $$d/ds/dataset.npz ] && continue; \
	  $(BIN)/seaskin-sim testbed --out $$d/tb --loads 20 --design corners --seed 100001 \
	    --serial $$s --no-progress; \
	  $(BIN)/seaskin-host dataset build --taxels $$d/tb/taxels.blf \
	    --reference $$d/tb/reference.csv --out $$d/ds; done
	nice $(BIN)/seaskin-host train $$(for i in $$(seq 1 $(GEN_SKINS)); do \
	  printf -- "--data $(GEN_WORK)/GEN-%02d/ds " $$i; done) --generic --skin-maps \
	  --out $(GEN_WORK)/generic-cnn --name generic-cnn --no-baselines
	nice $(BIN)/seaskin-host evaluate --model $(GEN_WORK)/generic-cnn \
	  --skins $(foreach s,$(UNSEEN),$(GEN_WORK)/$(s)/ds) \
	  --fit-data $(foreach s,$(UNSEEN),$(GEN_WORK)/$(s)/fit/ds) --adapt input,finetune

# The dive accuracy benchmark: a 100 m dive at 1 m/s with three fingers (skins DV-0100,
# .1, .2), each skin calibrated on its own testbed and contact-spread run (a model per
# serial: the dive's regrasps land a millimetre or two off the testbed's centre), then
# the gateway's replay scored against the reference.
DIVE_WORK ?= build/bench-dive
# the calibration covers the loads the dive's grasps reach (CAL_LOAD_SCALE, above)
bench-dive: $(VENV)/.installed
	$(BIN)/seaskin-sim dive --out $(DIVE_WORK)/dive --fingers 3 --depth-m 100 \
	  --descent-m-s 1 --grasps 6 --serial DV-0100 --seed 11 --no-progress
	@set -e; for s in $(UNSEEN); do d=$(DIVE_WORK)/$$s; \
	  [ -f $(DIVE_WORK)/models/$$s/card.json ] && continue; \
	  $(BIN)/seaskin-sim testbed --out $$d/tb --loads $(UNSEEN_LOADS) --seed 7 --serial $$s \
	    --load-scale $(CAL_LOAD_SCALE) --no-progress; \
	  $(BIN)/seaskin-host dataset build --taxels $$d/tb/taxels.blf \
	    --reference $$d/tb/reference.csv --out $$d/ds --baseline $(DATASET_BASELINE); \
	  $(MAKE) --no-print-directory spread-run SERIAL=$$s WORK=$$d \
	    SPREAD_LOAD_SCALE=$(CAL_LOAD_SCALE); \
	  nice $(BIN)/seaskin-host train --data $$d/ds --data $$d/spread/ds \
	    --out $(DIVE_WORK)/models/$$s --no-baselines --ood-spread $$d/spread/ds; done
	$(BIN)/seaskin-host evaluate --dive $(DIVE_WORK)/dive --models $(DIVE_WORK)/models

# The slip detector's benchmark (issue 18): 300 held-out grasps of the simulator's grip
# scenario (seeds from 100000; 1..99 tuned it) through the gateway's Pipeline with the
# shipped models, beside the fixed-μ friction cone; figures printed, JSON/CSV written.
GRIP_GRASPS ?= 300
bench-grip: $(VENV)/.installed
	$(BIN)/seaskin-host grip evaluate --grasps $(GRIP_GRASPS) --out build/grip-eval \
	  --plot docs/img/grip_slip.png

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .mypy_cache .ruff_cache
