# walkswap — set-up, tests and the demo.
#
#   make demo    create .venv if missing, install what is missing, run the demo job
#   make test    the same set-up, then the whole test suite (slow tests included)
#   make bench   the benchmarks (see BENCHMARKS.md)
#   make check-wheel  build the wheel, install it in a fresh venv, run the demo there
#
# Works on a fresh Debian 12 machine with Python 3.11 (run as root, or with the
# system packages below already installed).

PYTHON   ?= python3
VENV     := .venv
BIN      := $(VENV)/bin
STAMP    := $(VENV)/.walkswap-installed
# EGL on Mesa for headless rendering; ffmpeg for the H.264 preview movie;
# openimageio-tools (oiiotool) so the tests can check the passes with a real client;
# blender (with python3-numpy for its glTF importer) so the tests import the BVH and
# glTF exports in a real client; openexr (exrheader, exrinfo) so they check the EXRs
# with OpenEXR's own tools too.
SYSPKGS  := libegl1 libegl-mesa0 libgl1-mesa-dri ffmpeg openimageio-tools openexr blender \
            python3-numpy
PLUGINS  := $(wildcard plugins/*/pyproject.toml)
export PYOPENGL_PLATFORM := egl

.PHONY: all test test-fast check-wheel demo bench sysdeps venv clean

all: test

sysdeps:
	@missing=""; \
	for p in $(SYSPKGS); do dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" != 0 ]; then echo "walkswap needs the Debian packages:$$missing (run as root, or: sudo apt-get install$$missing)"; exit 1; fi; \
	  echo "installing system packages:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(BIN)/python:
	@$(PYTHON) -m venv $(VENV) 2>/dev/null || { \
	  echo "python venv module missing: installing python3-venv"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv && $(PYTHON) -m venv $(VENV); }
	@$(BIN)/python -m pip install -q --upgrade pip

$(STAMP): pyproject.toml $(PLUGINS) | $(BIN)/python
	@$(MAKE) --no-print-directory sysdeps
	$(BIN)/python -m pip install -q -e ".[test]"
	@for p in $(PLUGINS); do d=$$(dirname $$p); echo "installing plugin $$d"; $(BIN)/python -m pip install -q -e "$$d" || exit 1; done
	@touch $(STAMP)

venv: $(STAMP)

test: $(STAMP)
	@$(MAKE) --no-print-directory sysdeps
	$(BIN)/python -m pytest

test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

# the wheel in a fresh environment, running the full `walkswap demo -o DIR`
check-wheel: $(STAMP)
	WALKSWAP_WHEEL_DEMO=1 $(BIN)/python -m pytest tests/test_packaging.py

demo: $(STAMP)
	@$(MAKE) --no-print-directory sysdeps
	$(BIN)/walkswap demo -o out/demo

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf out .pytest_cache
