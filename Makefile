# deltamap — the two commands a newcomer needs are `make demo` and `make test`.
# Each installs missing Debian packages (idempotent), configures and builds first.

BUILD       ?= build
BUILD_ASAN  ?= build-asan
BUILD_TSAN  ?= build-tsan
BUILD_FUZZ  ?= build-fuzz
JOBS        ?= $(shell nproc)
CMAKE_FLAGS ?=
DEMO_OUT    ?= demo-out
# The sanitizer passes of `make test` (set SANITIZERS= to skip them locally).
SANITIZERS  ?= asan tsan

.PHONY: all deps configure build test test-release test-asan test-tsan demo bench fuzz format \
        format-check clean help package

all: build

help:
	@echo "make demo    - the warehouse team over LCM (deltamap-world + 3 deltamapd + deltamap-view):"
	@echo "               maps, metrics and plots in $(DEMO_OUT)/ (DEMO_SPEED=5 DEMO_DURATION=600)"
	@echo "make test    - build and run the whole test suite (Release, then ASan+UBSan and TSan)"
	@echo "make bench   - run the benchmarks and print their figures"
	@echo "make deps    - install the Debian packages (idempotent)"
	@echo "make fuzz    - run the libFuzzer targets for FUZZ_SECONDS each (clang)"
	@echo "make package - build the Debian package (deltamapd, tools, configs, systemd unit, lcm-spy)"
	@echo "make format  - clang-format the tree"

deps:
	@scripts/install-deps.sh

configure: deps
	@cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS) >/dev/null

build: configure
	@cmake --build $(BUILD) -j $(JOBS)

test: build
	@scripts/run-tests.sh $(BUILD) release
	@for s in $(SANITIZERS); do $(MAKE) --no-print-directory test-$$s || exit 1; done
	@echo "make test: all passes green"

test-release: build
	@scripts/run-tests.sh $(BUILD) release

# ASan+UBSan over the parsers, codecs, drivers and core (the default set keeps `make test` well
# under 30 minutes on 2 cores); `make test-asan ASAN_TARGETS=all` builds and runs everything.
ASAN_TARGETS ?= core_types_test core_grid_test core_scan_test core_delta_mapper_test \
  delta_merge_test team_merge_test lms200_test hal_p2os_test serial_test hal_files_test \
  hal_carmen_test checked_decode_test tile_batch_test tile_codec_test lcmtypes_test \
  daemon_config_test exchange_test fuzz_replay_test core_motion_test daemon_persistence_test \
  daemon_transport_test daemon_rt_loop_test daemon_app_test deltamap_view_test \
  sensor_profiles_test forklift_body_test layout_generator_test team_world_test \
  core_slam_test hough_spectrum_test map_aligner_test core_coverage_test core_auction_test \
  coverage_tool_test coverage_link_test auction_codec_test
test-asan: deps
	@cmake -S . -B $(BUILD_ASAN) -G Ninja -DCMAKE_BUILD_TYPE=Release \
	  -DDELTAMAP_SANITIZER=address -DDELTAMAP_BUILD_BENCH=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build $(BUILD_ASAN) -j $(JOBS) --target $(ASAN_TARGETS)
	@scripts/run-tests.sh $(BUILD_ASAN) asan

# TSan over the threaded parts (queues, serial ports, drivers against emulators, LCM HAL): the
# test binaries labelled "threads".
TSAN_TARGETS ?= core_types_test serial_test hal_p2os_test lcm_hal_test lms200_hil_test hil_p2os_test \
  hal_backends_test world_server_test daemon_persistence_test daemon_transport_test \
  daemon_rt_loop_test daemon_app_test
test-tsan: deps
	@cmake -S . -B $(BUILD_TSAN) -G Ninja -DCMAKE_BUILD_TYPE=Release \
	  -DDELTAMAP_SANITIZER=thread -DDELTAMAP_BUILD_BENCH=OFF $(CMAKE_FLAGS) >/dev/null
	@cmake --build $(BUILD_TSAN) -j $(JOBS) --target $(TSAN_TARGETS)
	@scripts/run-tests.sh $(BUILD_TSAN) tsan

demo: build
	@scripts/demo.sh $(BUILD) $(DEMO_OUT)

bench: build
	@scripts/run-bench.sh $(BUILD)

# The Debian package (CPack): $(BUILD)/deltamap_<version>_<arch>.deb.
package: build
	@cd $(BUILD) && cpack -G DEB
	@ls -1 $(BUILD)/*.deb

FUZZ_SECONDS ?= 60
fuzz: deps
	@scripts/run-fuzzers.sh $(BUILD_FUZZ) $(FUZZ_SECONDS)

format:
	@git ls-files '*.h' '*.cpp' | xargs clang-format -i

format-check:
	@git ls-files '*.h' '*.cpp' | xargs clang-format --dry-run --Werror

clean:
	rm -rf $(BUILD) $(BUILD_ASAN) $(BUILD_TSAN) $(BUILD_FUZZ)
