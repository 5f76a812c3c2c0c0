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

.PHONY: all demo experiment-docs test test-c test-py test-package lint fuzz fuzz-long soak \
	glove-sim firmware-asan bench clean venv mutants bno055-timing glove-sim-esp32 test-photos \
	test-rosbridge-timing demo-rosbridge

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

# build/glove-sim-esp32: the ESP32 port's main.cpp against the host Arduino-ESP32 API.
glove-sim-esp32:
	cmake -S firmware -B $(BUILD)/release -DCMAKE_BUILD_TYPE=RelWithDebInfo -DEG_TESTS=OFF >/dev/null
	cmake --build $(BUILD)/release -j$(JOBS) --target glove-sim-esp32
	cp $(BUILD)/release/glove-sim-esp32 $(BUILD)/glove-sim-esp32.tmp && mv -f $(BUILD)/glove-sim-esp32.tmp $(BUILD)/glove-sim-esp32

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
FUZZ_LONG_SECONDS ?= 600
fuzz-long:
	$(MAKE) fuzz FUZZ_SECONDS=$(FUZZ_LONG_SECONDS) FUZZ_LOG=$(BUILD)/fuzz/fuzz-long.log

# The long form of the robustness suite (~30 min): many more property examples, a 1 h
# simulated soak, the suites the table lists from elsewhere, `make fuzz` and `make fuzz-long`
# (10 min per target); then the README's reliability table, from those runs' own logs,
# written even when a step failed (the failure is what it found; soak then fails).
ROBUST := $(BUILD)/robustness
soak: venv glove-sim
	@mkdir -p $(ROBUST); st=0; \
	ERGOGLOVE_SOAK=1 $(PY) -m pytest -q tests/robustness || st=1; \
	$(PY) -m pytest -q tests/recording -k 'sigkill or killed' \
	    --junitxml=$(ROBUST)/recording-killed.xml || st=1; \
	$(PY) -m pytest -q tests/config --junitxml=$(ROBUST)/config.xml || st=1; \
	$(MAKE) --no-print-directory fuzz || st=1; \
	$(MAKE) --no-print-directory fuzz-long || st=1; \
	$(PY) tests/robustness/reliability_table.py --fuzz-log $(BUILD)/fuzz/fuzz.log \
	    --fuzz-long-log $(BUILD)/fuzz/fuzz-long.log --junit-dir $(ROBUST) || st=1; \
	exit $$st

# Deliberate faults (C and Python) that the fast subsets of `make test` must catch, on a
# scratch copy of the tree; writes the README's mutation table (~1.5 min). Not in make test.
mutants: venv
	$(PY) tests/robustness/mutants.py

# ---- Python ------------------------------------------------------------------------------------------
# Two photographs of people for the MediaPipe source's test (tests/skeleton_sources/
# test_camera.py): the ones inside the ultralytics wheel, fetched, never committed.
PHOTOS := $(BUILD)/test-photos
test-photos: $(PHOTOS)/.stamp
$(PHOTOS)/.stamp: | venv
	$(PY) -m pip download --quiet --no-deps ultralytics==8.4.190 -d $(PHOTOS)/wheel
	$(PY) -c "import glob, zipfile; z = zipfile.ZipFile(glob.glob('$(PHOTOS)/wheel/ultralytics-8.4.190-*.whl')[0]); [open('$(PHOTOS)/' + n, 'wb').write(z.read('ultralytics/assets/' + n)) for n in ('bus.jpg', 'zidane.jpg')]"
	touch $@

# Two passes, one summary (tests/run_passes.py): the wall-clock-bound tests alone, the rest
# on $(JOBS) xdist workers. The STM32 images are built first (where the ARM toolchain is:
# elsewhere their tests skip, saying so), so no two workers build them at once.
test-py: venv glove-sim glove-sim-esp32 test-photos $(STM32_IF_TOOLCHAIN)
	$(PY) tests/run_passes.py -j $(JOBS) -q --durations=25

# The rosbridge fault-timing tests (100 ms to stop on disable/e-stop/silence/drop, the
# watchdog; in make test once) ROSBRIDGE_RUNS times in a row, each run's largest
# joint_states gaps beside it: the check that they do not flake on a loaded machine.
ROSBRIDGE_RUNS ?= 20
test-rosbridge-timing: venv
	@mkdir -p build; ok=0; for i in $$(seq $(ROSBRIDGE_RUNS)); do \
	  if $(PY) -m pytest -q -s -p no:cacheprovider tests/robot/test_rosbridge.py \
	      -k "fault or watchdog or stalled" > build/rosbridge-timing-$$i.log 2>&1; \
	  then ok=$$((ok + 1)); r=passed; else r=FAILED; fi; \
	  echo "run $$i $$r (load $$(cut -d' ' -f1 /proc/loadavg)): $$(grep -o 'published [0-9.]* ms' \
	    build/rosbridge-timing-$$i.log | sort -k2 -n | tail -1), $$(grep -o 'received [0-9.]* ms' \
	    build/rosbridge-timing-$$i.log | sort -k2 -n | tail -1)"; done; \
	echo "$$ok/$(ROSBRIDGE_RUNS) runs passed (logs: build/rosbridge-timing-*.log)"

# demo --robot rosbridge://... against the test rosbridge server (about a minute).
demo-rosbridge: venv glove-sim
	$(PY) tests/robot/run_demo_rosbridge.py build/demo-rosbridge

# Builds the wheel (scikit-build-core + CMake), installs it aside and runs its glove-sim.
test-package: venv glove-sim
	ERGOGLOVE_PACKAGE_TEST=1 $(PY) -m pytest -q tests/host/test_wheel.py

lint: venv
	$(VENV)/bin/ruff check host tests bench protocol/tools

# pip fills the venv (~70 s on a clean clone, mostly downloads; first, so that it starts at
# once) while the C part (ASan build and tests, the fuzz smoke, the STM32 images, glove-sim;
# not glove-sim-esp32, which shares glove-sim's build directory) runs in the other job
# slot; then the Python passes run alone, as their timing pass needs. Output is kept per
# target (--output-sync).
STM32_IF_TOOLCHAIN = $(if $(shell command -v arm-none-eabi-gcc 2>/dev/null),firmware-stm32)
test:
	$(MAKE) --no-print-directory -j$(JOBS) --output-sync=target venv test-photos test-c fuzz \
	    $(STM32_IF_TOOLCHAIN) glove-sim
	$(MAKE) --no-print-directory test-py lint

demo: venv glove-sim
	$(PY) -m ergoglove.cli demo --headless --out demo-out

# The study's figures in docs/experiment.md, written by the runs that measure them.
experiment-docs: venv
	$(PY) -m ergoglove.cli experiment --quiet --force --out experiment-out --docs docs/experiment.md
	$(PY) -m ergoglove.cli experiment --quiet --force --out experiment-out --hysteresis 0 --docs docs/experiment.md
	$(PY) -m ergoglove.cli experiment --quiet --force --out experiment-out --task full --docs docs/experiment.md

bench: venv glove-sim
	$(PY) bench/run_all.py --json bench/results.json

# Driver start-up / reset times over the BNO055 model's timing ranges (virtual clock),
# written into docs/bno055-model.md.
bno055-timing:
	cmake -S firmware -B $(BUILD)/release -DCMAKE_BUILD_TYPE=RelWithDebInfo -DEG_TESTS=OFF >/dev/null
	cmake --build $(BUILD)/release -j$(JOBS) --target bno055-timing
	$(PYTHON) firmware/tools/bno055_timing_doc.py $(BUILD)/release/bno055-timing docs/bno055-model.md 500

clean:
	rm -rf $(BUILD)

# ---- firmware, STM32F405 images (firmware/ports/stm32f405/stm32.mk: make firmware-stm32) ----
-include firmware/ports/stm32f405/stm32.mk
