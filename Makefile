# ergoglove -- one entry point for people and CI.
#   make demo    set up, then run the main job on the simulated glove (no hardware)
#   make test    set up, then run every test (C under ASan/UBSan, fuzz smoke, Python, HIL)
#   make bench   run the benchmarks and write bench/results.json
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
BUILD := build
JOBS ?= 2
FUZZ_SECONDS ?= 10

.PHONY: all demo test test-c test-py test-package lint fuzz fuzz-long soak glove-sim firmware-asan bench clean venv

all: glove-sim venv

# ---- Python environment ------------------------------------------------------------------------
$(VENV)/.stamp: pyproject.toml host/constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c host/constraints.txt -e '.[dev]'
	touch $@
venv: $(VENV)/.stamp

# ---- firmware, host build -------------------------------------------------------------------------
# build/glove-sim: optimised, what users and the demo run.
glove-sim:
	cmake -S firmware -B $(BUILD)/release -DCMAKE_BUILD_TYPE=RelWithDebInfo -DEG_TESTS=OFF >/dev/null
	cmake --build $(BUILD)/release -j$(JOBS) --target glove-sim
	cp $(BUILD)/release/glove-sim $(BUILD)/glove-sim.tmp && mv -f $(BUILD)/glove-sim.tmp $(BUILD)/glove-sim

# build/asan: everything under AddressSanitizer + UndefinedBehaviorSanitizer, with the tests.
firmware-asan:
	cmake -S firmware -B $(BUILD)/asan -DCMAKE_BUILD_TYPE=Debug -DEG_SANITIZE=ON >/dev/null
	cmake --build $(BUILD)/asan -j$(JOBS)

test-c: firmware-asan
	ctest --test-dir $(BUILD)/asan --output-on-failure -j$(JOBS)

# libFuzzer (clang): the frame receiver and the command parser. A short run in `make test`,
# a long one with `make fuzz-long` (FUZZ_SECONDS=3600 for an hour per target).
FUZZ_LOG ?= $(BUILD)/fuzz/fuzz.log
fuzz:
	CC=clang cmake -S firmware -B $(BUILD)/fuzz -DEG_FUZZ=ON -DEG_TESTS=OFF >/dev/null
	cmake --build $(BUILD)/fuzz -j$(JOBS)
	@mkdir -p $(BUILD)/fuzz/corpus
	@: > $(FUZZ_LOG)
	@for t in $(BUILD)/fuzz/fuzz_*; do \
	  [ -x $$t ] || continue; n=$$(basename $$t); mkdir -p $(BUILD)/fuzz/corpus/$$n; \
	  echo "fuzz: $$n for $(FUZZ_SECONDS) s" | tee -a $(FUZZ_LOG); \
	  $$t -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 $(BUILD)/fuzz/corpus/$$n \
	      firmware/fuzz/seeds 2>&1 | grep -E "stat::number_of_executed_units|ERROR|SUMMARY" \
	      | tee -a $(FUZZ_LOG); \
	  test $${PIPESTATUS[0]} -eq 0 || exit 1; \
	done
fuzz-long:
	$(MAKE) fuzz FUZZ_SECONDS=600 FUZZ_LOG=$(BUILD)/fuzz/fuzz-long.log

# The long form of the robustness suite (~17 min): many more property examples, a 1 h
# simulated soak, 5 min of libFuzzer per target; then the README's reliability table.
soak: venv glove-sim
	ERGOGLOVE_SOAK=1 $(PY) -m pytest -q tests/robustness
	$(MAKE) --no-print-directory fuzz FUZZ_SECONDS=300 FUZZ_LOG=$(BUILD)/fuzz/fuzz-long.log
	$(PY) tests/robustness/reliability_table.py --fuzz-log $(BUILD)/fuzz/fuzz.log \
	    --fuzz-long-log $(BUILD)/fuzz/fuzz-long.log

# ---- Python ------------------------------------------------------------------------------------------
test-py: venv glove-sim
	$(PY) -m pytest -q

# Builds the wheel (scikit-build-core + CMake), installs it aside and runs its glove-sim.
test-package: venv glove-sim
	ERGOGLOVE_PACKAGE_TEST=1 $(PY) -m pytest -q tests/host/test_wheel.py

lint: venv
	$(VENV)/bin/ruff check host tests bench protocol/tools

test: test-c fuzz test-py lint

demo: venv glove-sim
	$(PY) -m ergoglove.cli demo --headless --out demo-out

bench: venv glove-sim
	$(PY) bench/run_all.py --json bench/results.json

clean:
	rm -rf $(BUILD)

# ---- firmware, STM32F405 images (firmware/ports/stm32f405/stm32.mk: make firmware-stm32) ----
-include firmware/ports/stm32f405/stm32.mk
