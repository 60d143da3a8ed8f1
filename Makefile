# spiking-rtod-rig: the root build entry.
#   make demo      set up, then run the E4 arena demo on the emulator
#   make test      set up, then run the whole test suite (what CI runs)
#   make lint      the layout: import-linter's layer contracts, no import cycle in a package, pyflakes' checks (ruff)
#   make bench     set up, then run the benchmarks (prints figures)
#   make firmware  real AVR build of the Romeo firmware + size check
#   make fuzz      libFuzzer harnesses of the firmware, FUZZ_SECONDS each (20)
#   make test-asan E1-E4 and the fault scenarios on the ASan+UBSan build of every native module
#   make coverage  the suite on the gcov build: reports + test map -> out/coverage
#   make coverage-ci  the firmware unit tests only on the gcov build (what CI prints)
#   make mutate    mutation score of the firmware units -> out/mutate (after make coverage)
PY ?= python3
STAMP := build/.setup-stamp

.PHONY: setup demo test lint test-asan bench firmware fuzz coverage coverage-ci mutate clean
setup: $(STAMP)
# not the firmware or core sources: an edit there is rebuilt by the rig's
# stale-module guard (rtod_link.native) in build/native, which setup shares
$(STAMP): CMakeLists.txt pyproject.toml tools/setup.sh
	PY=$(PY) tools/setup.sh
	@mkdir -p build && touch $@

demo: setup
	$(PY) -m rtod_tools.cli demo --out out/demo

SPINNAKER_PY := $(CURDIR)/build/spinnaker-venv/bin/python

# the whole suite (lockstep emulator target, two workers), then the scenario
# tests again on the emulated robot in real time over loopback (the bench
# wiring, no boards), and on the lockstep emulator with fast-forward off
# (every quantum stepped, every loop() pass run: the same results); then a
# subset on both Romeo tiers, native and its AVR ELF on simavr, whose
# verdicts must agree or be explained by a marginal decision (~20 s).
# --durations: the slowest tests of a stage, printed (the suite's time budget).
# --dist worksteal: a worker that runs out takes queued tests from the other
# (conftest.py starts the longest modules first)
SIMAVR_SUBSET := e3_object_appearing or near_distance_fires or turn_timeout_500ms or wifi_stalls_across or boards_say_who
# what a failing run leaves (docs/ci.md): JUnit XML per stage and, for each
# failing rig test, its evidence under out/ci/<stage>/<test id>/
CI_OUT := out/ci
ci_args = --junitxml=$(CI_OUT)/junit-$(1).xml --rig-artifacts=$(CI_OUT)/$(1)
# the packages' layers (pyproject.toml [tool.importlinter], docs/architecture.md),
# no import cycle inside a package ([tool.rtod.import-cycles]) and pyflakes'
# checks (ruff, [tool.ruff]: an undefined or unused name); a few seconds
lint: setup
	$(PY) -m ruff check --no-cache .
	$(PY) -c "from importlinter.cli import lint_imports_command as m; m()" --no-cache
	$(PY) -m rtod_tools.import_cycles

# the emu stage's pytest workers (the CI machine has 2 cores; 3 measured no
# faster on a fresh clone: docs/ci.md "The suite's time")
TEST_WORKERS ?= 2
# Two stages are bound by real time and run beside the emu stage (their
# output printed when all are done, kept in out/ci/<stage>.log; any
# failing fails make test): emu-rt, hil_tests on the emulated robot in real
# time over loopback (~80 s of wall for ~20 s of CPU), and realtime, the
# tests marked `realtime` (processes paced to the wall clock: rtod emu
# sessions, the live viewer, the bench path; ~3 min of wall for ~40 s of
# CPU), which the emu stage leaves out so that its two workers never wait
# on the wall clock. Their rigs use free loopback ports and the tests measure
# their own lateness (EmuRtRig.lateness_ms). The no-ff and both stages
# (virtual time, ~25 s of CPU together) follow the realtime stage in its
# background chain, so that they never load a core while a real-time test
# runs and their ~20 s of wall overlap the emu stage's instead of following
# it. Each prints how long before the emu stage it ended.
stage = $(PY) -m pytest $(2) $(call ci_args,$(1)) >$(CI_OUT)/$(1).log 2>&1; \
	  echo $$? $$(date +%s) >$(CI_OUT)/$(1).end
beside = ( $(call stage,$(1),$(2)) ) &
after = read rc end <$(CI_OUT)/$(1).end; d=$$((emu_end - end)); \
	if [ $$d -ge 0 ]; then when="$$d s before"; else when="$$((-d)) s after"; fi; \
	echo "---- the $(1) stage (beside the emu stage, ended $$when it; exit $$rc): $(CI_OUT)/$(1).log"; \
	cat $(CI_OUT)/$(1).log; [ $$rc = 0 ] || bad=1
test: setup lint
	@rm -rf $(CI_OUT); mkdir -p $(CI_OUT)
	@if [ -x $(SPINNAKER_PY) ]; then export RTOD_SPYNNAKER_PYTHON=$(SPINNAKER_PY); fi; \
	$(call beside,emu-rt,hil_tests --rig-target emu-rt -m "not realtime" -rs) \
	( $(call stage,realtime,-m realtime -rs --durations=10); \
	  $(call stage,no-ff,hil_tests -n 2 --durations=10 --rig-no-fast-forward -m "not realtime"); \
	  $(call stage,both,hil_tests --romeo-core both -m "not realtime" -k "$(SIMAVR_SUBSET)") ) & \
	$(PY) -m pytest -n $(TEST_WORKERS) --dist worksteal --durations=25 -m "not realtime" $(call ci_args,emu); emu=$$?; \
	emu_end=$$(date +%s); wait; bad=0; $(call after,emu-rt); $(call after,realtime); \
	$(call after,no-ff); $(call after,both); [ $$emu = 0 ] && [ $$bad = 0 ]

# firmware coverage (tools/rtod_tools/coverage/README.md): the whole suite
# on the gcov build (build/coverage), then the mutation campaign, niced
coverage: setup
	$(PY) -m rtod_tools.cli coverage run

# the short run CI prints: the firmware units' own unit tests on the gcov build
# (no board modules built), their line / branch figures per unit
coverage-ci: setup
	$(PY) -m rtod_tools.cli coverage run --no-build --no-map --out out/coverage-ci --data build/coverage-data-ci -- -q -n 2 firmware/tests

mutate: setup
	nice -n 10 $(PY) -m rtod_tools.cli coverage mutate

bench: setup
	$(PY) tools/bench/run_all.py

firmware:
	$(MAKE) -C firmware

FUZZ_SECONDS ?= 20
fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) tools/fuzz.sh

# the closed loop on the sanitizer build (build/asan): both cores and the
# kernel with -fsanitize=address,undefined, the ASan runtime preloaded into
# Python (leak checks off: the interpreter's own); any report fails it
ASAN_SECONDS ?= 12
# only what the scenarios load (the CI time: each image is a build of its core)
ASAN_IMAGES := romeo_ble romeo_ble_test huzzah32 huzzah32_auth kernel
test-asan: setup
	RTOD_SANITIZE=1 $(PY) -m rtod_emu.native $(ASAN_IMAGES) >/dev/null
	rm -rf build/asan-reports && mkdir -p build/asan-reports
	RTOD_SANITIZE=1 LD_PRELOAD="$$(gcc -print-file-name=libasan.so)" \
	  ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:log_path=build/asan-reports/asan \
	  UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1:log_path=build/asan-reports/ubsan \
	  $(PY) -m rtod_tools.asan_run --seconds $(ASAN_SECONDS)

clean:
	rm -rf build out firmware/build
