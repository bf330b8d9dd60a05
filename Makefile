# The two set-up commands of the README, and a few helpers. Each installs missing Debian packages.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: deps configure build test demo asan bench clean

deps:
	@scripts/install-deps.sh

# The test build leaves the benchmarks out (`make bench` adds them): they are no tests, and CI's
# time is better spent on the sanitizer run.
configure: deps
	@cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DDVS_BUILD_BENCH=OFF $(CMAKE_FLAGS) > /dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@cd $(BUILD) && ctest --output-on-failure --no-tests=error -j $(JOBS)

# The demo needs the `dvs` program only: the tests are not built for it.
demo: configure
	@cmake --build $(BUILD) -j $(JOBS) --target dvs_cli
	@scripts/demo.sh $(BUILD)

# -O1 -g1: the sanitizers need little optimisation and only line tables for their reports, and
# the build stays quick enough for CI. No NDEBUG: DVS_ASSERT's internal checks are on here (the
# Release tests build without them, so that every file shares one precompiled header). The
# library's functions header-only here, as its users compile them (the Release build compiles
# them once, in dvs_prebuilt): each run tests one of the two ways.
asan: deps
	@# Open MPI's own allocations read as leaks to the sanitizer: the MPI tests run in the Release suite.
	@cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=None -DDVS_BUILD_BENCH=OFF -DDVS_PREBUILT_FUNCTIONS=OFF -DDVS_WITH_MPI=OFF \
	  -DCMAKE_CXX_FLAGS="-O1 -g1 -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all" > /dev/null
	@cmake --build build-asan -j $(JOBS)
	@# Compile-fail and install tests run no code of ours, and the MS3 training example is the
	@# library's pipeline again at full size (minutes under the sanitizers): the Release run covers them.
	@cd build-asan && ctest --output-on-failure --no-tests=error -j $(JOBS) -E 'compile_fail|consumer|train_ms3_example'

bench: deps
	@cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release -DDVS_BUILD_BENCH=ON $(CMAKE_FLAGS) > /dev/null
	@cmake --build $(BUILD) -j $(JOBS)
	@$(BUILD)/bench/dvs_bench_net --benchmark_filter='/16/' --benchmark_min_time=1

clean:
	rm -rf $(BUILD) build-asan
