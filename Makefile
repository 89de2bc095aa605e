# hsusim: top-level entry points. `make run` and `make test` work on a fresh Debian bookworm
# machine as root (they install what is missing first).
JOBS ?= 2
BUILD ?= build
ASAN_BUILD ?= build-asan
CMAKE_FLAGS ?=

.PHONY: all deps build asan run test test-release test-asan bench clean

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

test: test-release test-asan

bench: build
	@for b in $(BUILD)/bin/bench_*; do echo "== $$b"; $$b || exit 1; done

clean:
	rm -rf $(BUILD) $(ASAN_BUILD)
