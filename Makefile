# One-command setup and entry points. Every target bootstraps the virtual
# environment first (python3 -m venv .venv, pip install -r requirements.txt,
# pip install -e .); a stamp file makes later runs fast and re-installs when
# requirements.txt, setup.py, setup.cfg or package.xml change.

PYTHON ?= python3
VENV   ?= .venv
VPY    := $(VENV)/bin/python
STAMP  := $(VENV)/.quad_gpebo_installed.stamp
RSTAMP := $(VENV)/.quad_gpebo_rotorpy.stamp
PYTEST_ARGS ?=

.PHONY: setup rotorpy test test-timing experiment bench layers lint clean distclean

setup: $(STAMP)

$(VPY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): requirements.txt setup.py setup.cfg package.xml | $(VPY)
	$(VPY) -m pip install --disable-pip-version-check -r requirements.txt
	$(VPY) -m pip install --disable-pip-version-check -e .
	$(VPY) -m quad_sim.cli.warm --warm
	touch $@

# the optional RotorPy plant backend (plant.backend: rotorpy); `make test` installs it so its tests run
rotorpy: $(RSTAMP)

$(RSTAMP): requirements-rotorpy.txt $(STAMP)
	$(VPY) -m pip install --disable-pip-version-check -r requirements-rotorpy.txt
	touch $@

# two workers, whole files each (--dist loadfile: a module's fixtures run once); every test leases its own
# ROS domain machine-wide (test/conftest.py), so the workers never share a DDS graph. 1027 tests: 381 s with
# two workers, 607 s serial, on the idle 2-core machine.
test: $(STAMP) $(RSTAMP)
	$(VPY) -m pytest -q -n 2 --dist loadfile $(PYTEST_ARGS)

test-timing: $(STAMP)
	$(VPY) -m pytest -q -m timing_sensitive $(PYTEST_ARGS)

experiment: $(STAMP)
	$(VENV)/bin/quad-gpebo experiment --via-nodes --json results/paper.json

bench: $(STAMP)
	$(VENV)/bin/quad-gpebo bench

layers: $(STAMP)
	$(VPY) scripts/layers_diagram.py --write docs/layers.md

lint: $(STAMP)
	$(VENV)/bin/ruff check .

clean:
	rm -rf build install log *.egg-info .pytest_cache .ruff_cache .hypothesis
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)
