# gyro_platform: the two commands are `make demo` and `make test`.  Both make or reuse .venv.
SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SOURCES := $(shell find gyro_platform config launch foxglove -type f \( -name "*.py" -o -name "*.yaml" -o -name "*.json" \)) setup.py setup.cfg package.xml

# Every process that starts DDS here stays on loopback, in a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export AMENT_PREFIX_PATH := $(CURDIR)/$(VENV)
export MPLBACKEND := Agg
DOMAIN = $(shell echo $$(( ($$$$ % 90) + 10 )))

.PHONY: venv test demo bench colcon-check clean
venv: $(STAMP)

$(VENV)/.deps: requirements.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo 'make: installing the pinned dependencies into $(VENV) (a few minutes the first time)'
	$(PY) -m pip install --quiet -r requirements.txt
	@touch $@

# The package is installed non-editable so that its data files (ament index marker, config)
# land under .venv/share exactly as colcon puts them under install/.
# The stamp takes the time the install began: a source edited during the compile is newer.
$(STAMP): $(VENV)/.deps $(SOURCES)
	@touch $(STAMP).begun
	$(PY) -m pip install --quiet --no-deps --no-build-isolation --force-reinstall .
	@rm -rf build *.egg-info
	@# Compile the numba kernels into the installed package's cache once (1-2 min), so the
	@# node, the CLI and the tests start warm (a changed source drops the whole cache: jit.py).
	@# It shows a bar per kernel group (a line per group when not on a terminal).
	@echo 'make: compiling the numba kernels (1-2 min after each install)'
	cd /tmp && $(CURDIR)/$(PY) -m gyro_platform.warm
	@mv $(STAMP).begun $@

test: $(STAMP)
	ROS_DOMAIN_ID=$(DOMAIN) $(VENV)/bin/pytest -q test

demo: $(STAMP)
	ROS_DOMAIN_ID=$(DOMAIN) $(PY) -m gyro_platform.demo

bench: $(STAMP)
	ROS_DOMAIN_ID=$(DOMAIN) $(PY) bench/run_all.py

# colcon with Debian's colcon + python3-colcon-ros: checks the install layout a ROS machine gets.
colcon-check: $(STAMP)
	$(VENV)/bin/pytest -q test/test_colcon_layout.py

clean:
	rm -rf $(VENV) build install log .pytest_cache
