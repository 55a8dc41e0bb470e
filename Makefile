# clot_ros: the two commands are `make run` and `make test`.
# On first use they create .venv with the pinned versions of requirements.txt, then build the
# package with colcon (real lib/clot_ros/<exe> layout and ament index) into install/.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.requirements-$(shell sha1sum requirements.txt | cut -c1-12)
# Environment of every command below: the venv's ROS wheels, then the colcon install (setup.bash).
ROS_ENV := export AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH}"; \
	source "$(VENV)/bin/activate"; source install/setup.bash; \
	export ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST};
RUN_ARGS ?= -p frequency_hz:=35.0 -p duration_s:=60.0 -p real_time_factor:=0.0

.PHONY: venv build run test test-fast lint bench clean

venv: $(STAMP)

$(STAMP): requirements.txt
	@echo "clot_ros: creating $(VENV) with pinned requirements (first use only)" >&2
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	touch $(VENV)/COLCON_IGNORE
	$(VENV)/bin/python -m clot_ros.ros2cli_standin --install $(VENV)/bin
	printf '#!/bin/sh\nexec "%s" -m clot_ros "$$@"\n' "$(CURDIR)/$(VENV)/bin/python" > $(VENV)/bin/clot-ros
	chmod +x $(VENV)/bin/clot-ros
	rm -f $(VENV)/.requirements-* && touch $@

# tf2_msgs (for /tf, /tf_static) has no PyPI wheel: where no tf2_msgs is importable from outside
# install/ (a pip-only machine), build interfaces/tf2_msgs (geometry2's TFMessage definition) with
# colcon-cmake against the venv's ROS wheels, after pointing the wheels' CMake exports at the
# venv's Python headers (interfaces/fix_wheel_cmake_exports.py: idempotent, nothing else touched).
# On a full ROS install the system's tf2_msgs is found and nothing is built (interfaces/ holds a
# COLCON_IGNORE, so a workspace build never finds this copy either).
TF2_MSGS_INSTALLED := python -c "import sys, tf2_msgs; sys.exit('$(CURDIR)/install/' in tf2_msgs.__file__)"

build: venv
	mkdir -p log && source $(VENV)/bin/activate && export AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)" && \
	  if ! $(TF2_MSGS_INSTALLED) 2>/dev/null; then \
	    python interfaces/fix_wheel_cmake_exports.py $(VENV) && \
	    colcon --log-base log build --paths interfaces/tf2_msgs --build-base build \
	      --install-base install --cmake-args -DBUILD_TESTING=OFF > log/colcon-build-tf2_msgs.out 2>&1 \
	      || { cat log/colcon-build-tf2_msgs.out >&2; exit 1; }; \
	  fi && \
	  colcon --log-base log build --base-paths . --build-base build --install-base install \
	    --symlink-install > log/colcon-build.out 2>&1 || { cat log/colcon-build.out >&2; exit 1; }
	$(VENV)/bin/python -m clot_ros.compile_kernels
	@echo "clot_ros: built into install/ (colcon), numba kernels compiled and cached" >&2

run: build
	$(ROS_ENV) ros2 run clot_ros sim_node --ros-args $(RUN_ARGS)

# The test files on PYTEST_WORKERS processes (pytest-xdist; a file's tests stay on one worker,
# in order, with its fixtures): the suite mostly waits on rigs, alone it used ~0.7 of two cores.
# PYTEST_WORKERS=0: one process. Each worker collects every test file and holds a ROS domain
# for each (test/ros_domains.py, ~47 of the 100): more than two workers run out of domains.
PYTEST_WORKERS ?= 2
test: build
	$(ROS_ENV) python -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile --durations=20 test

# The tests that start no ROS node and run no long simulation (markers ros, slow): < 1 min.
test-fast: venv
	export AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH}"; \
	  source "$(VENV)/bin/activate"; python -m pytest -q -m "not ros and not slow" test

# ruff (ament_flake8 + ament_pep257 rules), mypy (mypy.ini), and no private rclpy API
# outside clot_ros/ros/.
lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy --config-file mypy.ini
	@! grep -rnE '\._time_source\b|_parameter_overrides\b|_callback_type\b|\._parameters\b|Node\.executor\.f(get|set)' clot_ros \
	  --include='*.py' | grep -v '^clot_ros/ros/' || \
	  { echo 'private rclpy API outside clot_ros/ros/ (above)' >&2; exit 1; }

bench: build
	$(ROS_ENV) for b in bench/bench_*.py; do echo "== $$b" >&2; python "$$b" || exit 1; done

clean:
	rm -rf build install log
