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

DEB_PACKAGES := blender cmake g++ make zip pybind11-dev python3-dev python3-pybind11 libglm-dev libxxhash-dev \
  libopenexr-dev libopenvdb-dev libboost-iostreams-dev libgtest-dev libegl-dev libgl-dev libgles-dev libomp-dev \
  python3-numpy python3-scipy python3-pytest python3-skimage python3-matplotlib \
  clang-format nodejs xz-utils patchelf slurm-wlm munge

RUFF_WASM   := @astral-sh/ruff-wasm-nodejs@0.17.4

.PHONY: deps build native addon package lint test test-native test-python test-blender test-farm test-asan asan \
  fuzz demo bench bench-farm clean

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
	@cp $(NATIVE)/lucent_native*.so $(NATIVE)/lucent_vdb_reader $(BUILD)/addon/lucent/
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

# Sanitizer tier (issue 17): the module and the C++ tests built with ASan+UBSan in build/asan, the C++
# tests, then a fixed-seed fuzz pass (tests/fuzz) of the module's functions and file readers (the add-on's
# pure-Python cache reader has no native code to sanitize: make fuzz covers it). The uninstrumented
# Python loads the instrumented module with libasan preloaded; leak checking is off (CPython keeps its
# arenas to exit).
ASAN_BUILD  := $(BUILD)/asan
ASAN_FLAGS  := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
ASAN_ENV    := LD_PRELOAD="$$($(CXX) -print-file-name=libasan.so) $$($(CXX) -print-file-name=libstdc++.so)" \
  ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:allocator_may_return_null=1:handle_segv=1 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ASAN_FUZZ_N ?= 10000
N           ?= 100000
FUZZ_OUT    ?= $(BUILD)/fuzz

asan:
	@cmake -S native -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=Asan -DPython3_EXECUTABLE=$(PYTHON) \
	  -DCMAKE_CXX_FLAGS="-O1 -g $(ASAN_FLAGS)" -DCMAKE_C_FLAGS="-O1 -g $(ASAN_FLAGS)" \
	  -DCMAKE_EXE_LINKER_FLAGS="$(ASAN_FLAGS)" -DCMAKE_SHARED_LINKER_FLAGS="$(ASAN_FLAGS)" \
	  -DCMAKE_MODULE_LINKER_FLAGS="$(ASAN_FLAGS)" \
	  $(if $(CCACHE),-DCMAKE_CXX_COMPILER_LAUNCHER=$(CCACHE) -DCMAKE_C_COMPILER_LAUNCHER=$(CCACHE)) >/dev/null
	@cmake --build $(ASAN_BUILD) -j $(JOBS)

test-asan: asan
	@cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:handle_sigfpe=0 UBSAN_OPTIONS=print_stacktrace=1 \
	  ctest --output-on-failure -j $(JOBS) --timeout 600
	@$(ASAN_ENV) LUCENT_NATIVE_DIR=$(abspath $(ASAN_BUILD)) $(PYTHON) tests/fuzz/fuzz.py \
	  --seed 1 -n $(ASAN_FUZZ_N) --sanitized --skip cache.lookup --out $(ASAN_BUILD)/fuzz

# The long campaign on the release build (make fuzz N=... [SEED=...] [FUZZ_OUT=...]); add SANITIZED=1 to run
# it on build/asan, HANG=10 for issue 17's limit (no answer in HANG s is a hang; by default 10 s, 30 s
# sanitized). Chunks of different seeds in different FUZZ_OUT folders: tests/fuzz/fuzz.py --merge.
fuzz: $(if $(SANITIZED),asan,native)
	@$(if $(SANITIZED),$(ASAN_ENV) LUCENT_NATIVE_DIR=$(abspath $(ASAN_BUILD)),LUCENT_NATIVE_DIR=$(abspath $(NATIVE))) \
	  $(PYTHON) tests/fuzz/fuzz.py --seed $${SEED:-1} -n $(N) $(if $(SANITIZED),--sanitized) \
	  $(if $(HANG),--hang-seconds $(HANG)) --out $(FUZZ_OUT)

demo: deps build
	@$(BLENDER_RUN) --python $(BUILD)/addon/lucent/cli.py -- --demo --frames 1-24 --out $(BUILD)/demo --render --render-size 512 --sheet docs/images/demo_contact_sheet.png

bench: build
	@$(PYTHON) bench/bench_engine.py

# Farm overhead per task against bake time, on the local Slurm (bench/farm_results.md).
bench-farm: deps build
	@LUCENT_BUILD=$(abspath $(BUILD)) $(PYTHON) bench/farm_overhead.py

clean:
	rm -rf $(BUILD)
