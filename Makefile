# Time-sensitive coverage control: one Makefile for the whole tree.
# Each folder adds its own rules in a `*.mk` fragment (included below); this file holds
# the shared flags, the object/program/unit-test mechanisms and the top-level targets.

SHELL := /bin/bash
.DEFAULT_GOAL := all
.DELETE_ON_ERROR:
.SUFFIXES:

BUILD  ?= build
OUT    ?= out
VENV   ?= .venv
PY     := $(VENV)/bin/python
CC     ?= cc
ifeq ($(origin CC),default)
CC := gcc
endif

# Shared warning discipline: C99, warnings as errors.
WARN     := -Wall -Wextra -Wconversion -Wdouble-promotion -Wshadow -Werror
CSTD     := -std=c99
OPT      ?= -O2 -g
CPPFLAGS := -D_POSIX_C_SOURCE=200809L
# Include paths by layer: proto sees itself and the generated tables; firmware adds its own
# tree; host adds firmware's (the SocketCAN edge, the command-line parser, the robot loop for
# tsc-sim) and its own; tests and tools see all. So a firmware file that includes a host
# header does not compile; tests/lint/layers.py checks the finer edges inside each tree.
PROTO_INC    := -Iproto -I$(BUILD)/gen
FIRMWARE_INC := $(PROTO_INC) -Ifirmware
HOST_INC     := $(FIRMWARE_INC) -Ihost
layer_inc = $(if $(filter proto/% $(BUILD)/gen/%,$(1)),$(PROTO_INC),$(if $(filter firmware/%,$(1)),$(FIRMWARE_INC),$(HOST_INC)))
CFLAGS   := $(CSTD) $(WARN) $(OPT)
SANFLAGS := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
LDLIBS   := -lm
CHECK_CFLAGS := $(shell pkg-config --cflags check 2>/dev/null)
CHECK_LIBS   := $(shell pkg-config --libs check 2>/dev/null)

# Per-tree extra flags: the firmware is float-only and must not touch doubles.
$(BUILD)/obj/firmware/%.o $(BUILD)/san/obj/firmware/%.o: XCFLAGS += -fno-math-errno
# Test code uses Check, whose float assertions take doubles, and tests/unit/tsc_check.h.
$(BUILD)/obj/tests/%.o $(BUILD)/san/obj/tests/%.o: XCFLAGS += $(CHECK_CFLAGS) -Wno-double-promotion -Itests/unit

objs     = $(patsubst %.c,$(BUILD)/obj/%.o,$(1))
san_objs = $(patsubst %.c,$(BUILD)/san/obj/%.o,$(1))

# $(eval $(call program,PATH,SOURCES[,LIBS]))  a host program at PATH (plain variant only)
define program
ALL_BINS += $(1)
$(1): $(call objs,$(2))
	@mkdir -p $$(@D)
	$$(CC) $$(CFLAGS) -o $$@ $$^ $(3) $$(LDLIBS)
endef

# $(eval $(call san_program,PATH,SOURCES[,LIBS]))  the same from the ASan+UBSan objects
define san_program
SAN_PROGRAMS += $(1)
$(1): $(call san_objs,$(2))
	@mkdir -p $$(@D)
	$$(CC) $$(CFLAGS) $$(SANFLAGS) -o $$@ $$^ $(3) $$(LDLIBS)
endef

# $(eval $(call unit_test,NAME,SOURCES))  a Check test, built plain and sanitized
define unit_test
UNIT_TESTS += $(BUILD)/tests/$(1)
SAN_UNIT_TESTS += $(BUILD)/san/tests/$(1)
$(BUILD)/tests/$(1): $(call objs,$(2))
	@mkdir -p $$(@D)
	$$(CC) $$(CFLAGS) -o $$@ $$^ $$(CHECK_LIBS) $$(LDLIBS)
$(BUILD)/san/tests/$(1): $(call san_objs,$(2))
	@mkdir -p $$(@D)
	$$(CC) $$(CFLAGS) $$(SANFLAGS) -o $$@ $$^ $$(CHECK_LIBS) $$(LDLIBS)
endef

# Fragments append to: ALL_BINS, SAN_PROGRAMS, UNIT_TESTS, TEST_TARGETS, BENCH_TARGETS, CROSS_TARGETS,
# LINT_TARGETS, DEMO_TARGETS, GEN_HEADERS (generated headers every object may include).
ALL_BINS :=
SAN_PROGRAMS :=
UNIT_TESTS :=
SAN_UNIT_TESTS :=
TEST_TARGETS :=
BENCH_TARGETS :=
CROSS_TARGETS :=
LINT_TARGETS :=
DEMO_TARGETS :=
GEN_HEADERS :=

# In layer order: a fragment uses only what the fragments before it define, and no fragment
# includes another.
FRAGMENT_DIRS := proto firmware/core firmware/kobuki firmware/port firmware/port/linux \
                 firmware/robot firmware/sil firmware/main firmware/port/mcu tests/pil \
                 host/opt host/dispatch host/sim tests/eval tests/fuzz tests/fault tests tools
include $(foreach d,$(FRAGMENT_DIRS),$(sort $(wildcard $(d)/*.mk)))

# Two variants of every object: plain (build/obj) and sanitized (build/san/obj).
# Generated headers come first: any object may include them.
$(BUILD)/obj/%.o: %.c | $(GEN_HEADERS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(call layer_inc,$<) $(CFLAGS) $(XCFLAGS) -MMD -MP -c $< -o $@
$(BUILD)/san/obj/%.o: %.c | $(GEN_HEADERS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(call layer_inc,$<) $(CFLAGS) $(XCFLAGS) $(SANFLAGS) -MMD -MP -c $< -o $@


.PHONY: all deps test test-long test-unit demo cross bench lint clean help

all: $(ALL_BINS)

## deps: install Debian packages and the Python venv (idempotent; a second run takes seconds)
deps:
	@tools/deps.sh

## test-unit: every Check test, plain then under ASan+UBSan
test-unit: $(UNIT_TESTS) $(SAN_UNIT_TESTS)
	@set -e; for t in $(UNIT_TESTS) $(SAN_UNIT_TESTS); do echo "== $$t"; CK_DEFAULT_TIMEOUT=120 $$t; done

# Runs each phase of $(1) in order, saying how long each took; stops at the first failure.
run_phases = set -e; for t in $(1); do s=$$(date +%s); \
    $(MAKE) --no-print-directory $$t; echo "$(2): $$t passed in $$(( $$(date +%s) - s )) s"; done

# Everything the test phases run, built first on every core (the phases themselves run one
# at a time: the vcan scenarios are timing-sensitive).
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
TEST_BUILD = all $(UNIT_TESTS) $(SAN_UNIT_TESTS) $(SAN_PROGRAMS) $(FUZZ_BINS) $(FAULT_BRIDGE) \
             $(MCU_BIN) $(PIL_GEN) $(PIL_REPLAY) $(PIL_COMPARE) $(PIL_M4_REPLAY)

## test: the README's test command: deps, build, then every test phase
test: deps
	@$(MAKE) --no-print-directory -j$(JOBS) $(TEST_BUILD)
	@$(call run_phases,test-unit $(TEST_TARGETS),test)

## test-long: the long batteries make test leaves out (tool start-up in the guest, junk, sanitizers, valgrind)
test-long: deps
	@$(MAKE) --no-print-directory -j$(JOBS) $(TEST_BUILD)
	@$(call run_phases,$(LONG_TARGETS),test-long)

demo: deps
	@$(MAKE) --no-print-directory $(DEMO_TARGETS)

cross:
	@$(MAKE) --no-print-directory $(CROSS_TARGETS)

bench: all
	@if [ -z "$(BENCH_TARGETS)" ]; then echo "make bench: no benchmarks built yet"; exit 1; fi
	@$(MAKE) --no-print-directory $(BENCH_TARGETS)

lint: $(LINT_TARGETS)

clean:
	rm -rf $(BUILD) $(OUT)

help:
	@grep -hE '^## ' $(MAKEFILE_LIST) | sed 's/^## //'

-include $(shell find $(BUILD) -name '*.d' 2>/dev/null)
