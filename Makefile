# caepso-ros2: build and test entry points. Everything sets itself up on a fresh clone:
#   make test        setup (venv + colcon build, both skipped when unchanged), then the whole
#                    test suite, long tests included (on TEST_JOBS=2 workers; see CONTRIBUTING.md)
#   make test-quick  the same without the long tests (about 5 minutes); make test-long: those only
#   make run         setup, then $(CAEPSO_RUN)
#   make bench       setup, then every bench/*.py
#   make setup       Python environment (.venv) + colcon build + the upstream ros2 tools (ros2
#                    launch/run/topic/node/param, from ../shared/ros2-upstream when it exists);
#                    make build: colcon build only; make tools: the ros2 tools only
#   make freeze      rewrite constraints.txt from .venv;  make clean / distclean
# See scripts/setup.sh for the two modes (PyPI wheels, or a sourced ROS 2 Jazzy).

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := test

ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
VENV := $(ROOT)/.venv
# Stamps: make skips the steps by modification time; scripts/setup.sh then checks the content
# hashes itself (a touched file with the same content does not reinstall or rebuild).
DEPS_STAMP := $(VENV)/.caepso/deps.stamp
BUILD_STAMP := $(ROOT)/build/.caepso-build.stamp
# The ros2 tools (scripts/setup.sh tools): remade when .venv is, or when their sources change.
TOOLS_STAMP := $(VENV)/.caepso/ros2-upstream.stamp
UPSTREAM := $(or $(CAEPSO_ROS2_UPSTREAM),$(abspath $(ROOT)/../shared/ros2-upstream))
TOOLS_INPUTS := scripts/setup.sh $(wildcard $(UPSTREAM)/install.sh $(UPSTREAM)/README.md)

# In system mode (ROS_DISTRO=jazzy) the pip inputs are requirements-system.txt.
DEPS_INPUTS := requirements.txt constraints.txt requirements-system.txt scripts/setup.sh
# What a colcon build depends on (Python modules do not: --symlink-install). Folders are listed
# too: their modification time changes when a file is added or removed.
PKG_DIRS := $(patsubst %/package.xml,%,$(wildcard */package.xml))
BUILD_INPUTS := $(wildcard $(foreach d,$(PKG_DIRS),$(d)/package.xml $(d)/setup.py $(d)/setup.cfg \
  $(d)/CMakeLists.txt $(d)/resource $(d)/resource/* $(d)/msg $(d)/msg/* $(d)/srv $(d)/srv/* \
  $(d)/launch $(d)/launch/* $(d)/config $(d)/config/* $(d)/rviz $(d)/rviz/* \
  $(d)/knowledge $(d)/knowledge/* $(d)/sweeps $(d)/sweeps/*))

# In the activated environment (. ./activate).
IN_ENV := . $(ROOT)/activate &&
PYTEST := $(IN_ENV) python -m pytest
PYTEST_ARGS ?=
# every test folder once: each package's test/ (what `colcon test` runs for it), and tests/ for
# anything still there (its helpers are shared by all)
TEST_DIRS := $(wildcard caepso_common/test world_sim/test caepso_ros/test launch_scripts/test) tests
CAEPSO_RUN ?= caepso run --engine ros --controller caepso

.PHONY: setup deps build tools test test-quick test-long run bench bench-speed freeze clean distclean

# The colcon build and the tools' install need the venv, not each other: side by side on a fresh
# clone (scripts/setup.sh takes a lock of each; its build sheds make's job server, see there).
setup: $(DEPS_STAMP)
	@$(MAKE) --no-print-directory --silent -j2 $(BUILD_STAMP) $(TOOLS_STAMP)

tools: $(TOOLS_STAMP)

# setup.sh makes the stamp only once the tools are there: without their sources this runs (and
# says so in one line) every time, and installs them once they appear.
$(TOOLS_STAMP): $(DEPS_STAMP) $(TOOLS_INPUTS)
	@scripts/setup.sh tools

deps: $(DEPS_STAMP)

$(DEPS_STAMP): $(DEPS_INPUTS)
	@scripts/setup.sh deps
	@touch $@

$(BUILD_STAMP): $(DEPS_STAMP) $(BUILD_INPUTS) $(ROOT)/install/setup.bash
	@scripts/setup.sh build
	@touch $@

# No recipe: when install/ is gone this "remakes" it, which makes the build stamp out of date
# (the stamp itself lives in build/, so removing either folder rebuilds).
$(ROOT)/install/setup.bash: ;

# colcon build only (always runs; Python edits never need it, new entry points or files do).
build: $(DEPS_STAMP)
	@scripts/setup.sh build --force
	@touch $(BUILD_STAMP)

# The suite runs on TEST_JOBS pytest workers (pytest-xdist), a file per worker at a time: most of a
# test's time is waiting for processes, DDS discovery and timers. On 2 cores 3 workers took 734 s
# against about 1,260 s for one process, but their load made two timing-bound tests fail; 2 is the
# default. Each worker has its own ROS_DOMAIN_ID (conftest.py). TEST_JOBS=0: one process.
TEST_JOBS ?= 2
# --no-loadscope-reorder: xdist would hand out the files with the most tests first, which left the
# longest files (few tests, minutes each) for the end; conftest.py puts those first instead
XDIST := $(if $(filter 0,$(TEST_JOBS)),,-n $(TEST_JOBS) --dist loadgroup --no-loadscope-reorder)

# -m "": no marker filter (pytest.ini deselects the long tests by default, for quick runs)
test: setup
	$(PYTEST) -q -m "" $(XDIST) $(TEST_DIRS) $(PYTEST_ARGS)

test-quick: setup
	$(PYTEST) -q $(XDIST) $(TEST_DIRS) $(PYTEST_ARGS)

# pytest exits 5 when it selects no test: that is fine here (no long test yet). Selection is
# checked first, quietly, so that the last pytest summary of CI is a run that executed tests.
test-long: setup
	@rc=0; $(PYTEST) --collect-only -q -m long $(TEST_DIRS) >/dev/null 2>&1 || rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "test-long: no test is marked long yet, nothing to run"; exit 0; fi; \
	  rc=0; $(PYTEST) -q -m long $(XDIST) $(TEST_DIRS) $(PYTEST_ARGS) || rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "test-long: no long tests selected"; exit 0; fi; exit $$rc

run: setup
	$(IN_ENV) $(CAEPSO_RUN)

bench: setup
	@shopt -s nullglob; benches=(bench/*.py); \
	  if [ $${#benches[@]} -eq 0 ]; then echo "bench: no bench/*.py yet"; exit 0; fi; \
	  for b in "$${benches[@]}"; do echo "== $$b"; $(IN_ENV) python "$$b"; done

# The figures of bench/README.md "Speed" in one sequence (about 30 minutes on 2 cores, quiet): in-process, the ros
# engine beside the raw DDS barrier at 5-50 robots, segment rates, the full protocol's wall time.
bench-speed: setup
	$(IN_ENV) python bench/bench_engines.py --skip-ros && python bench/bench_ros.py && python bench/bench_paper.py --full

freeze: deps
	@scripts/setup.sh freeze

# Build outputs and test caches; keeps .venv (distclean removes it too).
clean:
	rm -rf build install log .pytest_cache .hypothesis
	find . -name __pycache__ -type d -not -path './.venv/*' -prune -exec rm -rf {} +

distclean: clean
	rm -rf .venv build-ros2-upstream
