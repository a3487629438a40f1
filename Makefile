# Lucent: `make demo` runs the main job on a built-in scene; `make test` runs every test tier.
PYTHON      := /usr/bin/python3
BLENDER     ?= blender
BUILD       := build
NATIVE      := $(BUILD)/native
JOBS        ?= $(shell nproc)
# ccache, where installed, shares object files between clones and worktrees of the project.
CCACHE      := $(shell command -v ccache 2>/dev/null)
export CCACHE_BASEDIR := $(abspath .)
# Headless Blender: no display, surfaceless EGL for EEVEE, and a real exit code.
BLENDER_ENV := env -u DISPLAY -u WAYLAND_DISPLAY EGL_PLATFORM=surfaceless
BLENDER_RUN := $(BLENDER_ENV) $(BLENDER) -b --factory-startup -noaudio --python-exit-code 1

DEB_PACKAGES := blender cmake g++ make zip pybind11-dev python3-dev python3-pybind11 libglm-dev \
  libopenexr-dev libopenvdb-dev libboost-iostreams-dev libgtest-dev libegl-dev libgl-dev libgles-dev libomp-dev \
  python3-numpy python3-scipy python3-pytest python3-skimage python3-matplotlib \
  clang-format nodejs npm xz-utils patchelf slurm-wlm munge

RUFF_WASM   := @astral-sh/ruff-wasm-nodejs@0.17.4

.PHONY: deps build native addon package lint test test-native test-python test-blender test-farm demo bench \
  bench-farm clean

deps:
	@missing=$$(dpkg-query -W -f='$${Package} $${Status}\n' $(DEB_PACKAGES) 2>/dev/null | \
	  awk '$$4 != "installed" {print $$1}'; for p in $(DEB_PACKAGES); do \
	  dpkg-query -W $$p >/dev/null 2>&1 || echo $$p; done | sort -u); \
	if [ -n "$$missing" ]; then \
	  echo "installing: $$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	fi

build: native addon

native:
	@cmake -S native -B $(NATIVE) -DCMAKE_BUILD_TYPE=Release -DPython3_EXECUTABLE=$(PYTHON) \
	  $(if $(CCACHE),-DCMAKE_CXX_COMPILER_LAUNCHER=$(CCACHE) -DCMAKE_C_COMPILER_LAUNCHER=$(CCACHE)) >/dev/null
	@cmake --build $(NATIVE) -j $(JOBS)

# build/addon/lucent: the add-on package with the native module inside; build/lucent.zip installs it.
addon: native
	@rm -rf $(BUILD)/addon/lucent && mkdir -p $(BUILD)/addon/lucent
	@cp -r addon/. $(BUILD)/addon/lucent/
	@find $(BUILD)/addon/lucent -name '__pycache__' -prune -exec rm -rf {} +
	@rm -f $(BUILD)/addon/lucent/README.md
	@cp $(NATIVE)/lucent_native*.so $(BUILD)/addon/lucent/
	@cp native/lucent_native.pyi $(BUILD)/addon/lucent/
	@cd $(BUILD)/addon && rm -f ../lucent.zip && zip -qr ../lucent.zip lucent

# ruff (ruff.toml) and clang-format (.clang-format); tools/lint.py says which ruff it runs.
lint: $(BUILD)/tools/node_modules/@astral-sh/ruff-wasm-nodejs/package.json
	@$(PYTHON) tools/lint.py

$(BUILD)/tools/node_modules/@astral-sh/ruff-wasm-nodejs/package.json:
	@command -v ruff >/dev/null || npm install --silent --no-audit --no-fund --prefix $(BUILD)/tools $(RUFF_WASM)
	@mkdir -p $(dir $@) && touch $@

# A self-contained add-on for Blender's own downloads: the module and the libraries it needs, with an
# $ORIGIN rpath (tools/package.py says what stays with the system).
package: addon
	@$(PYTHON) tools/package.py

test: deps build package test-native test-python test-blender test-farm

test-native:
	@cd $(NATIVE) && ctest --output-on-failure -j $(JOBS)

test-python:
	@LUCENT_BUILD=$(abspath $(BUILD)) $(PYTHON) -m pytest -q tests/python

test-blender:
	@$(BLENDER_RUN) --python tests/blender/run.py -- -q tests/blender

# A chunked bake on a real Slurm: tests/farm/slurm_local.sh starts (as root) a private one-node
# cluster for the session and stops it afterwards (docs/farm.md).
test-farm: deps build
	@LUCENT_BUILD=$(abspath $(BUILD)) $(PYTHON) -m pytest -q tests/farm

demo: deps build
	@$(BLENDER_RUN) --python $(BUILD)/addon/lucent/cli.py -- --demo --frames 1-24 --out $(BUILD)/demo --render --sheet docs/images/demo_contact_sheet.png

bench: build
	@$(PYTHON) bench/bench_engine.py

# Farm overhead per task against bake time, on the local Slurm (bench/farm_results.md).
bench-farm: deps build
	@LUCENT_BUILD=$(abspath $(BUILD)) $(PYTHON) bench/farm_overhead.py

clean:
	rm -rf $(BUILD)
