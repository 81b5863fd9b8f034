# Two commands for a fresh Debian machine with Python 3.11:
#   make demo   runs the main job on the shipped sample
#   make test   runs the test suite
# Both create or update the virtual environment in .venv/ first, as do the targets for working on the code:
#   make test-fast   the tests not marked slow (under 2 minutes)
#   make test-extended   the further end-to-end cases make test leaves out (tests marked extended)
#   make lint        the import contracts and ruff

PYTHON ?= python3.11
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
APT_PACKAGES := blender libusb-1.0-0 xvfb xauth python3.11-venv
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: setup system-packages demo test test-fast test-extended lint bench addon

setup: system-packages $(STAMP)

system-packages:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
		echo "Installing Debian packages:$$missing"; \
		$(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

$(STAMP): pyproject.toml constraints.txt
	[ -x $(VPY) ] || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q -c constraints.txt -e ".[test]"
	touch $(STAMP)

DEMO_PHOTOS := sample_models/photos/foundation_built_through_23
DEMO_OUT ?= demo-output

demo: setup
	blender -b --factory-startup --python-exit-code 1 --python addon/batch.py -- \
		sample_models/foundation.ifc --photos $(DEMO_PHOTOS) --expect-step 24 -o $(DEMO_OUT)

# Under 20 minutes on 2 cores: the extended cases, minutes each, repeat in kind what others here test.
test: setup
	$(VPY) -m pytest -m "not extended"

test-extended: setup
	$(VPY) -m pytest -m extended

# Leaves out what renders, reconstructs, runs blender or takes over 2 s (tests/conftest.py marks those slow).
test-fast: setup
	$(VPY) -m pytest -m "not slow"

lint: setup
	$(VPY) -m pytest -q tests/test_layering.py

bench: setup
	$(VPY) bench/run_all.py

addon: setup
	$(VPY) addon/build_extension.py
