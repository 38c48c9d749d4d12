# The README's two commands: `make run` and `make test`. Both install what is
# missing first (scripts/install-deps.sh is silent when nothing is), then build.
BUILD_DIR ?= build
ASAN_DIR ?= build-asan
JOBS ?= $(shell nproc)
# The daemon's configuration (README, "The two commands"): one device sim/hexapod/m3 on
# the built-in simulator, started homed; the hexapod file it names is config/m3.json.
CONFIG ?= config/hexapodd.json
HEXAPOD_FILE ?= config/m3.json
ARGS ?=

# bash for pipefail: a build seen through a filter still fails when the build fails.
SHELL := /bin/bash
.SHELLFLAGS := -o pipefail -c

# A build says what it compiles, links and reports (errors, warnings, a rerun of
# cmake), not the targets already up to date nor the directories make walks through:
# a build with nothing to do prints nothing.
QUIET_BUILD = -- --no-print-directory 2>&1 | sed -u -E \
  -e '/^\[ *[0-9]+%\] Built target /d' \
  -e '/^Consolidate compiler generated dependencies of target /d' \
  -e '/^g?make(\[[0-9]+\])?: (Entering|Leaving) directory /d'

.PHONY: all deps configure build asan test test-fast test-fuzz run bench clean

all: build

deps:
	@scripts/install-deps.sh

# Release at -O2 (benchmarks are measured here); the sanitizer build at -Og -g1, which
# compiles a third faster than -O1 with the sanitizers and keeps stack traces readable.
$(BUILD_DIR)/CMakeCache.txt: | deps
	@cmake -S . -B $(BUILD_DIR) -DCMAKE_BUILD_TYPE=Release > /dev/null

$(ASAN_DIR)/CMakeCache.txt: | deps
	@cmake -S . -B $(ASAN_DIR) -DCMAKE_BUILD_TYPE=Debug "-DCMAKE_CXX_FLAGS_DEBUG=-Og -g1" \
	  -DHEXAPOD_SANITIZE=ON -DHEXAPOD_BUILD_BENCH=OFF > /dev/null

build: deps $(BUILD_DIR)/CMakeCache.txt
	@cmake --build $(BUILD_DIR) -j $(JOBS) $(QUIET_BUILD)

asan: deps $(ASAN_DIR)/CMakeCache.txt
	@cmake --build $(ASAN_DIR) -j $(JOBS) $(QUIET_BUILD)

# Every test twice: the release build, then the address+undefined sanitizer build;
# then each libFuzzer target for a bounded time (clang, fuzz/run-bounded.sh). One test
# more than cores at a time: most of them wait on a daemon's or an emulator's clock.
FUZZ_SECONDS ?= 10
TEST_JOBS ?= $(shell echo $$(( $(JOBS) + 1 )))
test: build asan
	@ctest --test-dir $(BUILD_DIR) --output-on-failure -j $(TEST_JOBS) --timeout 600
	@ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --test-dir $(ASAN_DIR) --output-on-failure -j $(TEST_JOBS) --timeout 900
	@FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_JOBS=$(JOBS) fuzz/run-bounded.sh

test-fuzz: deps
	@FUZZ_SECONDS=$(FUZZ_SECONDS) FUZZ_JOBS=$(JOBS) fuzz/run-bounded.sh

test-fast: build
	@ctest --test-dir $(BUILD_DIR) --output-on-failure -j $(JOBS)

# hexapodd's lines on stdout say where it listens (the panel's URL, then the TCP port); a
# line after each says how to use it, so that it stands out from the log on stderr. The filter (sed -u: line
# by line) ignores SIGINT: Ctrl-C stops hexapodd, which is exec'd and shuts down in
# order, and the filter ends with hexapodd's output.
# The web panel is on too, at HTTP_PORT (docs/panel.md): its URL is printed as well.
HTTP_PORT ?= 8025
run: build
	@if [ -x $(BUILD_DIR)/server/hexapodd ]; then \
	  exec $(BUILD_DIR)/server/hexapodd --config $(CONFIG) --http-port $(HTTP_PORT) $(ARGS) > >(trap '' INT; exec sed -u -E \
	    -e 's|^hexapodd panel (.*)$$|&\nopen the panel in a browser: \1|' \
	    -e 's|^hexapodd listening on (.*):([0-9]+)$$|&\ntalk to it: telnet \1 \2, or $(BUILD_DIR)/clients/hexapod-console --host \1 --port \2|'); \
	else \
	  $(BUILD_DIR)/tools/hexapod-kin --config $(HEXAPOD_FILE) ik 0 0 4 0 0 0; \
	fi

# Benchmarks are not part of run/test: they are configured in when asked for.
bench: deps $(BUILD_DIR)/CMakeCache.txt
	@cmake -S . -B $(BUILD_DIR) -DHEXAPOD_BUILD_BENCH=ON > /dev/null
	@cmake --build $(BUILD_DIR) -j $(JOBS)
	@for b in kinematics motion sim server frames; do echo "== $$b"; $(BUILD_DIR)/bench/$${b}_bench; done
	@echo "== move (thesis move classes on the simulator)"; $(BUILD_DIR)/bench/move_bench
	@echo "== daemon"; $(BUILD_DIR)/bench/daemon_bench

clean:
	rm -rf $(BUILD_DIR) $(ASAN_DIR) build-fuzz

# The Debian package of the release build: build/packages/hexapodd_VERSION_ARCH.deb
# (packaging/CMakeLists.txt; docs/operations.md, "As a service").
.PHONY: package
package: build
	@cmake --build $(BUILD_DIR) --target package $(QUIET_BUILD)
