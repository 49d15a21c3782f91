# The two commands of the README: `make demo` and `make test`. Both set up
# .venv themselves; `make setup` is idempotent and a no-op run takes seconds
# (stamp files record what was installed from which inputs).
SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
VENV_ABS := $(abspath $(VENV))
PY := $(VENV_ABS)/bin/python
BUILD := build
STAMP_DEPS := $(VENV)/.stamp-deps
STAMP_MSGS := $(VENV)/.stamp-msgs
STAMP_PKGS := $(VENV)/.stamp-pkgs
MSG_SOURCES := $(shell find remodel_msgs -type f -not -name '*~')
PACKAGE_DIRS := remodel_common/remodel_common remodel_tactile/remodel_tactile remodel_vision/remodel_vision \
                remodel_grasp/remodel_grasp sim_serial/sim_serial remodel_bringup/remodel_bringup
# mypy --strict covers every module of the packages, nodes included: it finds them in the folders.
# Each test run gets a DDS domain of its own, limited to this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: help setup test lint typecheck demo demo-tactile bench weights lock clean

help:
	@echo "make demo   - set up, then run the grasp / re-grasp experiment (Figure 25) and write out/ (the main job)"
	@echo "make demo-tactile - the tactile chain alone (Figures 19-22), results in out/tactile/"
	@echo "make test   - set up, then lint, type-check and run the whole test suite"
	@echo "make setup  - create .venv, install pinned deps, build remodel_msgs, install the packages"
	@echo "make bench  - run the benchmarks under bench/"
	@echo "make weights - rebuild the segmentation network's weights from the shipped recipe into out/weights/"
	@echo "               (hours on 2 cores; needs ../shared/datasets; an interrupted run resumes at its stage)"

setup: $(STAMP_PKGS)

$(PY):
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11) and "ROS 2 Jazzy wheels need Python 3.11; set PYTHON=/path/to/python3.11")'
	$(PYTHON) -m venv $(VENV)

$(STAMP_DEPS): requirements.txt constraints.txt | $(PY)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt -c constraints.txt
	@touch $@

$(STAMP_MSGS): $(STAMP_DEPS) $(MSG_SOURCES)
	@echo "building remodel_msgs into $(VENV) (about 30 s)"
	AMENT_PREFIX_PATH=$(VENV_ABS) CMAKE_PREFIX_PATH=$(VENV_ABS) cmake -S remodel_msgs -B $(BUILD)/remodel_msgs \
	    -DCMAKE_INSTALL_PREFIX=$(VENV_ABS) -DBUILD_TESTING=OFF -DPython3_EXECUTABLE=$(PY) > $(BUILD).cmake.log 2>&1 \
	  && cmake --build $(BUILD)/remodel_msgs -j2 >> $(BUILD).cmake.log 2>&1 \
	  && cmake --install $(BUILD)/remodel_msgs >> $(BUILD).cmake.log 2>&1 \
	  || { tail -40 $(BUILD).cmake.log; echo "remodel_msgs build failed: full log in $(BUILD).cmake.log"; exit 1; }
	@touch $@

$(STAMP_PKGS): $(STAMP_MSGS) pyproject.toml
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	@# Compile Algorithm 1, the wire fits, the superpixels and the sphere checks once (numba caches them beside the source).
	$(PY) -c "from remodel_tactile.wire_fit import warm_up; warm_up()"
	$(PY) -c "from remodel_tactile.refined_fit import warm_up; warm_up()"
	$(PY) -c "from remodel_tactile.learned_fit import warm_up; warm_up()"
	$(PY) -c "from remodel_vision.superpixels import warm_up; warm_up()"
	$(PY) -c "from remodel_grasp.planning.spheres import warm_up; warm_up()"
	@touch $@

lint: setup
	$(VENV)/bin/ruff check .

typecheck: setup
	$(VENV)/bin/mypy $(PACKAGE_DIRS)

test: setup lint typecheck
	$(PY) -m pytest

demo: setup
	$(VENV)/bin/grasp_demo --output-dir out

demo-tactile: setup
	$(VENV)/bin/tactile_demo --output-dir out/tactile

weights: setup
	$(VENV)/bin/train_segmentation --recipe shipped --real-data ../shared/datasets --output out/weights/cable_seg.pt

bench: setup
	$(PY) bench/wire_accuracy.py
	$(PY) bench/tactile_rate.py
	$(PY) bench/vision_real.py --data ../shared/datasets
	$(PY) bench/vision_synth.py
	$(PY) bench/pg70_protocol.py
	$(PY) bench/planning.py
	$(PY) bench/regrasp.py
	$(PY) bench/tactile_soak.py

lock: setup
	(echo "# Every package of a working .venv, pinned (pip freeze --exclude-editable --all). Regenerate with 'make lock'."; \
	 $(PY) -m pip freeze --all --exclude-editable | grep -vE '^pip==') > constraints.txt

clean:
	rm -rf $(BUILD) $(BUILD).cmake.log install log out
