# Two commands do everything: `make demo` (the main job) and `make test`.
# Each does the missing setup first: .venv with pinned dependencies, then colcon build.
SHELL := /bin/bash
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
VENV ?= $(ROOT)/.venv
WS := $(ROOT)/ros2_ws
RUN := COLPITTS_SKIP_SETUP=1 $(ROOT)/env.sh
VENV_STAMP := $(VENV)/.installed
BUILD_STAMP := $(WS)/install/.built
PACKAGE_FILES := $(shell find $(WS)/src \( -name package.xml -o -name CMakeLists.txt -o -name '*.msg' -o -name '*.srv' \
                   -o -name '*.cmake' -o -name setup.py -o -name setup.cfg \) -not -path '*/.*')

.PHONY: setup build test demo bench lint clean

setup: $(BUILD_STAMP)

$(VENV_STAMP): $(ROOT)/requirements/base.txt $(ROOT)/requirements/ros-jazzy.txt $(ROOT)/requirements/constraints.txt $(ROOT)/scripts/setup_venv.sh
	COLPITTS_VENV=$(VENV) $(ROOT)/scripts/setup_venv.sh
	touch $@

$(BUILD_STAMP): $(VENV_STAMP) $(PACKAGE_FILES)
	cd $(WS) && flock $(WS)/.build.lock env COLPITTS_SKIP_SETUP=1 $(ROOT)/env.sh colcon --log-base $(WS)/log build --symlink-install \
	  --base-paths $(WS)/src --build-base $(WS)/build --install-base $(WS)/install
	touch $@

build: $(BUILD_STAMP)

test: setup lint
	$(RUN) python -m pytest -n 2 --durations=20 $(ROOT)/tests

demo: setup
	$(RUN) python -m colpitts_bringup --duration 70 --enable-at 20

bench: setup
	$(RUN) python $(ROOT)/bench/run.py

lint: setup
	cd $(ROOT) && $(RUN) ruff check --quiet . && $(RUN) ruff format --check --quiet .

clean:
	rm -rf $(WS)/build $(WS)/install $(WS)/log
