# Thin wrapper over CMake + Ninja. `make render` and `make test` are the README's two commands.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure build render test test-long check-long test-asan test-tsan fuzz bench bench-equal-time bench-mpi clean

all: build

deps:
	bash scripts/install-deps.sh

configure: deps
	@if [ ! -f $(BUILD)/build.ninja ]; then \
	  cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS); fi

build: configure
	cmake --build $(BUILD) -j $(JOBS)

render: build
	mkdir -p out
	$(BUILD)/src/speculum render scenes/default/scene.xml -o out/default.exr --png

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) -LE long

test-long: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS) -L long

# The long statistical runs (agreement suite, 64-spp references): the same as test-long.
check-long: test-long

# Sanitizer builds (CMakePresets.json): the fast tests under ASan+UBSan in build-asan, under
# TSan in build-tsan. Any report fails the test that triggered it. In build-tsan parallel loops
# run on std::thread instead of the uninstrumented oneTBB (src/speculum/core/parallel.h), so no
# suppressions are needed (scripts/tsan.supp).
test-asan: deps
	cmake --preset asan-ubsan
	cmake --build build-asan -j $(JOBS)
	ctest --preset asan-ubsan -j $(JOBS)

test-tsan: deps
	cmake --preset tsan
	cmake --build build-tsan -j $(JOBS)
	ctest --preset tsan -j $(JOBS)

# libFuzzer targets (fuzz/), built with clang in build-fuzz; needs scripts/install-fuzz-deps.sh.
# Each target runs FUZZ_SECONDS, one process at a time, on a working corpus (build-fuzz/corpus/,
# not committed) seeded from fuzz/corpus/; an input that crashes, leaks or takes longer than
# FUZZ_TIMEOUT seconds stops the run and is left as build-fuzz/artifacts/<target>-crash-* (or
# -leak-*, -timeout-*). Reproduce with build-fuzz/fuzz/fuzz_<target> <file>.
FUZZ_SECONDS ?= 60
FUZZ_TIMEOUT ?= 10
FUZZ_TARGETS = xml obj ply serialized image vol vdb
fuzz: deps
	bash scripts/install-fuzz-deps.sh
	@if [ ! -f build-fuzz/build.ninja ]; then \
	  CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	    -DSPECULUM_BUILD_TESTS=OFF -DSPECULUM_BUILD_BENCH=OFF -DSPECULUM_BUILD_FUZZ=ON \
	    -DSPECULUM_SANITIZE=fuzzer-no-link,address,undefined; fi
	cmake --build build-fuzz -j $(JOBS) $(addprefix --target fuzz_,$(FUZZ_TARGETS))
	for t in $(FUZZ_TARGETS); do \
	  mkdir -p build-fuzz/corpus/$$t build-fuzz/artifacts && \
	  (cd build-fuzz && LSAN_OPTIONS=suppressions=$(CURDIR)/tests/lsan.supp \
	     ./fuzz/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=$(FUZZ_TIMEOUT) \
	     -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix=artifacts/$$t- \
	     corpus/$$t ../fuzz/corpus/$$t) || exit 1; \
	done

# Benchmarks (bench/README.md): builds just the three programs, then runs them from the repo root
# so that they find ../shared/scenes. They print measurements and never fail on a timing.
bench: configure
	cmake --build $(BUILD) -j $(JOBS) --target bench_intersect bench_load bench_raycast
	$(BUILD)/bench/bench_intersect
	$(BUILD)/bench/bench_load
	$(BUILD)/bench/bench_raycast
	$(MAKE) bench-equal-time

# Equal-time integrator comparisons on the shared scenes (bench/equal_time/): one HTML report
# per scene in $(BUILD)/bench-equal-time/. BENCH_TIME=SECONDS changes the budget per render.
bench-equal-time: configure
	cmake --build $(BUILD) -j $(JOBS) --target speculum
	SPECULUM=$(BUILD)/src/speculum OUT=$(BUILD)/bench-equal-time bash bench/equal_time/run.sh

# MPI scaling efficiency from 1 to 2 ranks, one thread each (bench/mpi/scaling.sh; needs a
# build with SPECULUM_MPI, the default when Open MPI is installed). Prints a table; never fails
# on a timing.
bench-mpi: configure
	cmake --build $(BUILD) -j $(JOBS) --target speculum
	SPECULUM=$(BUILD)/src/speculum bash bench/mpi/scaling.sh

clean:
	rm -rf $(BUILD)
