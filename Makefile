# hsusim: top-level entry points. `make run` and `make test` work on a fresh Debian bookworm
# machine as root (they install what is missing first).
JOBS ?= 2
BUILD ?= build
ASAN_BUILD ?= build-asan
CMAKE_FLAGS ?=

FUZZ_BUILD ?= build-fuzz
TSAN_BUILD ?= build-tsan
REL_BUILD ?= build-rel
FUZZ_SECONDS ?= 30

.PHONY: all deps build asan run test test-release test-asan bench clean fuzz tsan rel load soak

all: build

deps:
	sh deploy/install-deps.sh all

build: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo $(CMAKE_FLAGS) >/dev/null
	cmake --build $(BUILD) -j$(JOBS)

asan: deps
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=Debug -DHSUSIM_SANITIZE=ON $(CMAKE_FLAGS) >/dev/null
	cmake --build $(ASAN_BUILD) -j$(JOBS)

# The main job: the server on 127.0.0.1:8080 with its database under var/ once the server
# is built; otherwise the CLI on the paper's 35-run test matrix.
run: build
	@if [ -x $(BUILD)/bin/hsusimd ]; then \
	  mkdir -p var && exec $(BUILD)/bin/hsusimd --listen 127.0.0.1:8080 --db var/hsusim.db --static-dir web; \
	else \
	  $(BUILD)/bin/hsusim paper; \
	fi

test-release: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS) --timeout 900

# Sanitizer pass: everything but the tests labelled slow.
test-asan: asan
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
	  ctest --output-on-failure -j$(JOBS) -LE slow --timeout 900

# libFuzzer harnesses (tests/fuzz/), each for FUZZ_SECONDS; fails on any crash, leak or
# sanitizer report.
fuzz: deps
	CC=clang cmake -S . -B $(FUZZ_BUILD) -DCMAKE_BUILD_TYPE=Debug -DHSUSIM_FUZZ=ON $(CMAKE_FLAGS) >/dev/null
	cmake --build $(FUZZ_BUILD) -j$(JOBS) --target fuzz_job fuzz_pset fuzz_series fuzz_rig_csv fuzz_http
	bash tests/fuzz/run_fuzz.sh $(FUZZ_BUILD) $(CURDIR) $(FUZZ_SECONDS)

# ThreadSanitizer build of the server and its concurrency tests (tests/test_srv_tsan.sh).
tsan: deps
	cmake -S . -B $(TSAN_BUILD) -DCMAKE_BUILD_TYPE=Debug -DHSUSIM_TSAN=ON $(CMAKE_FLAGS) >/dev/null
	cmake --build $(TSAN_BUILD) -j$(JOBS) --target hsusimd hsusim
	bash tests/test_srv_tsan.sh $(TSAN_BUILD) $(CURDIR)

# Load and soak on loopback against a release build (bench/load/; not part of `make test`).
rel: deps
	cmake -S . -B $(REL_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo $(CMAKE_FLAGS) >/dev/null
	cmake --build $(REL_BUILD) -j$(JOBS) --target hsusimd hsusim

load: rel
	bash bench/load/load.sh $(REL_BUILD) $(CURDIR)

soak: rel
	bash bench/load/soak.sh $(REL_BUILD) $(CURDIR)

test: test-release test-asan fuzz tsan

bench: build
	@for b in $(BUILD)/bin/bench_*; do echo "== $$b"; $$b || exit 1; done

clean:
	rm -rf $(BUILD) $(ASAN_BUILD)
