# Thin wrapper around CMake. `make` builds, `make test` builds and runs every test,
# `make run` runs the demo, `make bench` the benchmarks.
BUILD  ?= build
JOBS   ?= $(shell nproc)
CMAKE_FLAGS ?=
# The CUDA backend is built when nvcc is on the PATH; `make DD_CUDA=0` leaves it out.
DD_CUDA ?= $(if $(shell command -v nvcc 2>/dev/null),1,0)
DD_CUDA_CMAKE := $(if $(filter 1 ON on yes,$(DD_CUDA)),ON,OFF)

.PHONY: all deps configure test run bench clean fuzz test-arm64

all: configure
	cmake --build $(BUILD) -j $(JOBS)

deps:
	@scripts/ensure-deps.sh

configure: deps
	@grep -qs '^DD_CUDA:BOOL=$(DD_CUDA_CMAKE)$$' $(BUILD)/CMakeCache.txt || \
	  cmake -S . -B $(BUILD) $(CMAKE_FLAGS) -DDD_CUDA=$(DD_CUDA_CMAKE)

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
