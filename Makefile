# uavarm: the two set-up-free entry points are `make demo` and `make test`.
# Everything else here is a step they call; each step is skipped when already done.

SHELL := /bin/bash
.DEFAULT_GOAL := help

VENV      := .venv
PY        := $(VENV)/bin/python
PIP       := $(VENV)/bin/pip
UAVARM    := $(VENV)/bin/uavarm
PIO       := $(VENV)/bin/pio
BUILD     := build
STAMPS    := $(BUILD)/stamps

# ---------------------------------------------------------------- set-up
# Debian packages: installed by name, the versions tested are in the file (a notice, not an
# error, when the installed one differs).
DEB_LIST := tools/debian-packages.txt
# Python: every package, runtime and dev, pip and setuptools included, at the exact version and
# hashes of the lock; pyproject.toml keeps the ranges. Only `make lock` moves the lock.
LOCK     := requirements/lock.txt

.PHONY: setup
setup: $(STAMPS)/venv $(STAMPS)/debs $(STAMPS)/pio

$(STAMPS)/debs: scripts/install-debs.sh $(DEB_LIST)
	@mkdir -p $(STAMPS)
	@bash scripts/install-debs.sh $(DEB_LIST)
	@touch $@

# Installing exact pins also moves an existing venv's other versions to the lock's.
$(STAMPS)/venv: $(LOCK) pyproject.toml
	@mkdir -p $(STAMPS)
	@test -x $(PY) || python3 -m venv $(VENV)
	@$(PIP) install -q --require-hashes --no-deps -r $(LOCK)
	@$(PIP) install -q --no-deps --no-build-isolation -e .
	@out=$$($(PIP) check) || { echo "$$out" >&2; echo "(a dependency pyproject.toml names is not" \
	    "in $(LOCK)? \`make lock UPGRADE=\` adds it and moves nothing else)" >&2; exit 1; }
	@touch $@

# The lock, made by uv (pinned with hashes in requirements/uv.txt, installed into its own venv)
# for CPython 3.11 on x86_64 glibc Linux; the hashes cover every file of each release.
#   make lock                 every package to the newest release pyproject.toml allows
#   make lock UPGRADE=numpy   only these packages move (UPGRADE= : only what pyproject.toml
#                             changes force)
UV_VENV      := $(BUILD)/uv-venv
UV           := $(UV_VENV)/bin/uv
UPGRADE      ?= all
UV_COMPILE   := $(UV) pip compile --quiet --generate-hashes --python-version 3.11 \
                --python-platform x86_64-manylinux_2_36

$(UV): requirements/uv.txt
	@test -x $(UV_VENV)/bin/python || python3 -m venv $(UV_VENV)
	@$(UV_VENV)/bin/pip install -q --require-hashes --no-deps -r requirements/uv.txt
	@touch $@

.PHONY: lock
lock: $(UV)
	@$(UV_COMPILE) $(if $(filter all,$(UPGRADE)),--upgrade,$(addprefix --upgrade-package ,$(UPGRADE))) \
	    pyproject.toml requirements/build.in --extra dev -o $(LOCK)
	@$(UV_COMPILE) requirements/uv.in -o requirements/uv.txt
	@echo "$(LOCK) written; installing it"
	@$(MAKE) --no-print-directory setup

# PlatformIO from PyPI with the project's local platform and a tool-scons made from PyPI's scons.
$(STAMPS)/pio: $(STAMPS)/venv $(STAMPS)/debs scripts/setup-pio.py $(wildcard tools/pio/platform/*) $(wildcard tools/pio/platform/builder/*)
	@$(PY) scripts/setup-pio.py
	@touch $@

# ---------------------------------------------------------------- protocol
.PHONY: protocol
protocol: $(STAMPS)/venv
	@$(PY) -m uavarm.protocol.codegen

# ---------------------------------------------------------------- C++ tests of the firmware core
# Every .cpp under firmware/core and tests/cpp goes in; ONLY="dir1 dir2" narrows the set while
# working on one module (tests/cpp/testing_main.cpp is always in).
CORE_SRCS  := $(shell find firmware/core -name '*.cpp' 2>/dev/null | sort)
TEST_SRCS  := $(shell find tests/cpp -name '*.cpp' -not -path 'tests/cpp/m3/*' 2>/dev/null | sort)
ifdef ONLY
CORE_SRCS  := $(filter $(addsuffix %,$(ONLY)),$(CORE_SRCS))
TEST_SRCS  := $(sort tests/cpp/testing_main.cpp $(filter $(addsuffix %,$(ONLY)),$(TEST_SRCS)))
endif
CXX_INCS   := -Ifirmware -Iprotocol/generated/cpp -Itests/cpp
CXX_WARN   := -Wall -Wextra -Wshadow -Wdouble-promotion -Werror
CXX_COMMON := -std=c++17 -fno-exceptions -fno-rtti $(CXX_WARN) $(CXX_INCS) -MMD -MP

HOST_CXX      ?= g++
HOST_SAN      := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
HOST_OBJDIR   := $(BUILD)/test-host
HOST_OBJS     := $(patsubst %.cpp,$(HOST_OBJDIR)/%.o,$(CORE_SRCS) $(TEST_SRCS))
HOST_TEST_BIN := $(HOST_OBJDIR)/core_tests

$(HOST_OBJDIR)/%.o: %.cpp
	@mkdir -p $(dir $@)
	@echo "  CXX(host) $<"
	@$(HOST_CXX) $(CXX_COMMON) -O1 -g $(HOST_SAN) -DTESTING_TARGET_NAME='"host"' -c $< -o $@

$(HOST_TEST_BIN): $(HOST_OBJS)
	@$(HOST_CXX) $(HOST_SAN) $^ -o $@ -lm

.PHONY: test-cpp-host
test-cpp-host: $(HOST_TEST_BIN)
	@echo "== C++ core tests on the host (ASan + UBSan)"
	@ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1 $(HOST_TEST_BIN)

# Cortex-M3 build of the same tests, run under qemu (mps2-an385) with semihosting.
M3_CXX      := arm-none-eabi-g++
M3_ARCH     := -mcpu=cortex-m3 -mthumb
M3_OBJDIR   := $(BUILD)/test-m3
M3_SUPPORT  := $(wildcard tests/cpp/m3/*.cpp)
M3_OBJS     := $(patsubst %.cpp,$(M3_OBJDIR)/%.o,$(CORE_SRCS) $(TEST_SRCS) $(M3_SUPPORT))
M3_TEST_ELF := $(M3_OBJDIR)/core_tests.elf

$(M3_OBJDIR)/%.o: %.cpp | $(STAMPS)/debs
	@mkdir -p $(dir $@)
	@echo "  CXX(m3)   $<"
	@$(M3_CXX) $(CXX_COMMON) $(M3_ARCH) -Os -g -ffunction-sections -fdata-sections \
	    -DTESTING_TARGET_NAME='"cortex-m3"' -c $< -o $@

$(M3_TEST_ELF): $(M3_OBJS) tests/cpp/m3/mps2_an385.ld
	@$(M3_CXX) $(M3_ARCH) --specs=rdimon.specs -Wl,-T,tests/cpp/m3/mps2_an385.ld \
	    -Wl,--gc-sections $(M3_OBJS) -o $@ -lm

.PHONY: test-cpp-m3
test-cpp-m3: $(M3_TEST_ELF)
	@echo "== C++ core tests on an emulated Cortex-M3 (qemu mps2-an385)"
	@bash tests/cpp/m3/run-qemu.sh $(M3_TEST_ELF)


# ---------------------------------------------------------------- firmware budget (a benchmark)
# The application on fake seams under qemu with an instruction-accurate clock; `uavarm bench`
# turns its JSON into instructions per task and the CPU load at 72 MHz.
BUDGET_OBJDIR := $(BUILD)/budget
BUDGET_SRCS   := bench/firmware/budget_main.cpp $(filter-out tests/cpp/testing_main.cpp,$(filter tests/cpp/fakes/% ,$(TEST_SRCS))) $(CORE_SRCS) tests/cpp/m3/startup.cpp
BUDGET_OBJS   := $(patsubst %.cpp,$(BUDGET_OBJDIR)/%.o,$(BUDGET_SRCS))
BUDGET_ELF    := $(BUDGET_OBJDIR)/budget.elf

$(BUDGET_OBJDIR)/%.o: %.cpp | $(STAMPS)/debs
	@mkdir -p $(dir $@)
	@echo "  CXX(m3)   $<"
	@$(M3_CXX) $(CXX_COMMON) $(M3_ARCH) -Os -g -ffunction-sections -fdata-sections -c $< -o $@

$(BUDGET_ELF): $(BUDGET_OBJS) tests/cpp/m3/mps2_an385.ld
	@$(M3_CXX) $(M3_ARCH) --specs=rdimon.specs -Wl,-T,tests/cpp/m3/mps2_an385.ld \
	    -Wl,--gc-sections $(BUDGET_OBJS) -o $@ -lm

.PHONY: fwbudget-elf fwbudget
fwbudget-elf: $(BUDGET_ELF)
fwbudget: $(STAMPS)/venv $(BUDGET_ELF) firmware
	@$(UAVARM) bench --only firmware

-include $(HOST_OBJS:.o=.d) $(M3_OBJS:.o=.d) $(BUDGET_OBJS:.o=.d)

# ---------------------------------------------------------------- fuzzing
FUZZ_SECONDS ?= 20
.PHONY: fuzz-short fuzz
fuzz-short: $(STAMPS)/venv $(STAMPS)/debs
	@if [ -f tests/fuzz/Makefile.inc ]; then $(MAKE) --no-print-directory -f tests/fuzz/Makefile.inc FUZZ_SECONDS=$(FUZZ_SECONDS) run; \
	 else echo "(no fuzz targets yet)"; fi
fuzz:
	@$(MAKE) --no-print-directory fuzz-short FUZZ_SECONDS=600

# ---------------------------------------------------------------- firmware builds (PlatformIO, offline)
.PHONY: firmware native
firmware: $(STAMPS)/pio
	@$(PIO) run -e opencm904
native: $(STAMPS)/pio
	@$(PIO) run -e native

# ---------------------------------------------------------------- Python checks
.PHONY: lint test-python
lint: $(STAMPS)/venv
	@echo "== ruff"
	@$(VENV)/bin/ruff check uavarm/ host/ sim/ protocol/ tests/ scripts/ tools/
	@echo "== mypy"
	@$(PY) scripts/typecheck.py

test-python: $(STAMPS)/venv native
	@echo "== pytest"
	@$(VENV)/bin/pytest

# ---------------------------------------------------------------- the two entry points
.PHONY: test demo
test: setup
	@$(MAKE) --no-print-directory test-cpp-host
	@$(MAKE) --no-print-directory test-cpp-m3
	@$(MAKE) --no-print-directory firmware
	@$(MAKE) --no-print-directory fuzz-short
	@$(MAKE) --no-print-directory lint
	@$(MAKE) --no-print-directory test-python

demo: setup native
	@bash scripts/demo.sh

# The fault campaign (docs/faults.md): `make test` runs every row in its short form; this is
# the long form (20 loopback runs of 1000 commands at 5 % damage, longer flights).
.PHONY: faults
faults: setup native
	@UAVARM_FAULTS_LONG=1 $(VENV)/bin/pytest -m faults -s

# The documented commands that take minutes (make test runs the fast ones).
.PHONY: docs-commands
docs-commands: setup native
	@UAVARM_DOCS_SLOW=1 $(VENV)/bin/pytest tests/python/test_docs_commands.py

.PHONY: help clean
help:
	@echo "make demo   simulated flight of the whole stack (does all set-up itself)"
	@echo "make test   every test (does all set-up itself)"
	@echo "make lock   refresh requirements/lock.txt (the only way the pinned versions move), then install it"
	@echo "other steps: setup protocol firmware native test-cpp-host test-cpp-m3 lint test-python fuzz docs-commands faults"
clean:
	rm -rf $(BUILD) .pio
