# Thin wrapper over CMake + Ninja. `make render` and `make test` are the README's two commands.
BUILD ?= build
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure build render test test-long bench clean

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

# Benchmarks (bench/README.md): builds just the two programs, then runs them from the repo root
# so that they find ../shared/scenes. They print measurements and never fail on a timing.
bench: configure
	cmake --build $(BUILD) -j $(JOBS) --target bench_intersect bench_load
	$(BUILD)/bench/bench_intersect
	$(BUILD)/bench/bench_load

clean:
	rm -rf $(BUILD)
