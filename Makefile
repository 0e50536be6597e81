# Thin wrapper around CMake. `make` builds, `make test` builds and runs every test,
# `make run` runs the demo, `make bench` the benchmarks.
BUILD  ?= build
JOBS   ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: all deps configure test run bench clean fuzz test-arm64

all: configure
	cmake --build $(BUILD) -j $(JOBS)

deps:
	@scripts/ensure-deps.sh

configure: deps
	@[ -f $(BUILD)/CMakeCache.txt ] || cmake -S . -B $(BUILD) $(CMAKE_FLAGS)

test: all
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

run: all
	@scripts/run-demo.sh $(BUILD)

bench: all
	$(BUILD)/bin/dd-bench ops

fuzz:
	@scripts/fuzz.sh

test-arm64:
	@scripts/test-arm64.sh

clean:
	rm -rf $(BUILD) build-arm64 build-fuzz
