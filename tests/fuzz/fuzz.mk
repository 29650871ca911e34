# tests/fuzz/: libFuzzer targets (clang, ASan + UBSan), `make fuzz`, `make test-fuzz` and
# `make fuzz-merge`. See tests/fuzz/README.md.
FUZZ_CC           ?= clang
# Seconds per target: make fuzz, and the bounded pass of make test (about 40 s in all).
FUZZ_SECONDS      ?= 60
FUZZ_TEST_SECONDS ?= 5
# Executions per target for make fuzz (libFuzzer -runs); empty: run FUZZ_SECONDS. A campaign:
# make fuzz FUZZ_TARGETS=fuzz_node FUZZ_RUNS=10000000 FUZZ_SECONDS=21600
FUZZ_RUNS         ?=
FUZZ_DIR          := $(BUILD)/fuzz
FUZZ_SRC          := tests/fuzz
FUZZ_SANFLAGS     := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
FUZZ_CFLAGS       := $(CSTD) $(WARN) -O1 -g $(FUZZ_SANFLAGS)

FUZZ_TARGETS := fuzz_node fuzz_kobuki fuzz_proto fuzz_csv
FUZZ_BINS    := $(addprefix $(FUZZ_DIR)/,$(FUZZ_TARGETS))

FUZZ_SRCS_fuzz_node   := $(FUZZ_SRC)/fuzz_node.c $(FW_CORE_SRCS)
FUZZ_SRCS_fuzz_kobuki := $(FUZZ_SRC)/fuzz_kobuki.c $(KOBUKI_SRCS)
FUZZ_SRCS_fuzz_proto  := $(FUZZ_SRC)/fuzz_proto.c $(PROTO_SRCS)
FUZZ_SRCS_fuzz_csv    := $(FUZZ_SRC)/fuzz_csv.c $(TSC_CSV_SRCS)

# Largest input per target: enough for long programs, small enough to keep runs fast.
FUZZ_MAX_LEN_fuzz_node   := 1024
FUZZ_MAX_LEN_fuzz_kobuki := 2048
FUZZ_MAX_LEN_fuzz_proto  := 16
FUZZ_MAX_LEN_fuzz_csv    := 4096

# What a target links but does not aim at (fuzz_proto aims at the codec): edge coverage only.
FUZZ_LINKED_fuzz_node := $(PROTO_SRCS)

fuzz_objs = $(patsubst %.c,$(FUZZ_DIR)/obj/%.o,$(1))
fuzz_linked_objs = $(patsubst %.c,$(FUZZ_DIR)/obj-linked/%.o,$(1))

# The same per-tree flags as the gcc build: the firmware is float-only without errno.
$(FUZZ_DIR)/obj/firmware/%.o: FUZZ_XCFLAGS += -fno-math-errno
$(FUZZ_DIR)/obj/$(MONOCYPHER_DIR)/%.o $(FUZZ_DIR)/obj-linked/$(MONOCYPHER_DIR)/%.o: FUZZ_CFLAGS := $(CSTD) -O1 -g $(FUZZ_SANFLAGS) -w

# Comparison tracing (which lets libFuzzer solve magic values) for the code under test only:
# the harnesses' checks loop over every byte and took most of the time while guiding nothing,
# and so did the codec's range checks on every frame the node sends. Edges stay everywhere.
FUZZ_COV := -fsanitize=fuzzer-no-link
FUZZ_COV_EDGES := -fsanitize=fuzzer-no-link -fno-sanitize-coverage=trace-cmp
$(FUZZ_DIR)/obj/$(FUZZ_SRC)/%.o: FUZZ_COV := $(FUZZ_COV_EDGES)

# $(call fuzz_compile,FLAGS): one object of any fuzz build, with the layer's include path.
fuzz_compile = @mkdir -p $(@D) && $(FUZZ_CC) $(CPPFLAGS) $(call layer_inc,$<) $(1) $(FUZZ_XCFLAGS) -MMD -MP -c $< -o $@

$(FUZZ_DIR)/obj/%.o: %.c | $(GEN_HEADERS)
	$(call fuzz_compile,$(FUZZ_CFLAGS) $(FUZZ_COV))

$(FUZZ_DIR)/obj-linked/%.o: %.c | $(GEN_HEADERS)
	$(call fuzz_compile,$(FUZZ_CFLAGS) $(FUZZ_COV_EDGES))

define fuzz_target
$(FUZZ_DIR)/$(1): $(call fuzz_objs,$(FUZZ_SRCS_$(1))) $(call fuzz_linked_objs,$(FUZZ_LINKED_$(1)))
	@mkdir -p $$(@D)
	$$(FUZZ_CC) $$(FUZZ_CFLAGS) -fsanitize=fuzzer -o $$@ $$^ $$(LDLIBS)
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call fuzz_target,$(t))))

FUZZ_SPECS = $(foreach t,$(FUZZ_TARGETS),$(t):$(FUZZ_MAX_LEN_$(t)))

# ---- make fuzz-cov: line coverage of the code each target aims at, from the committed inputs
# The same sources built with clang's source-based coverage instead of the sanitizers, run
# once over the corpus and the regressions (-runs=0), then llvm-cov report.
FUZZ_COV_DIR := $(BUILD)/fuzz-cov
FUZZ_COV_CFLAGS := $(CSTD) $(WARN) -O0 -g -fprofile-instr-generate -fcoverage-mapping
FUZZ_AIM_fuzz_node   := $(FW_CORE_SRCS)
FUZZ_AIM_fuzz_kobuki := $(KOBUKI_SRCS)
FUZZ_AIM_fuzz_proto  := proto/tsc_codec.c $(PROTO_GEN_C)
FUZZ_AIM_fuzz_csv    := $(TSC_CSV_SRCS)

$(FUZZ_COV_DIR)/obj/firmware/%.o: FUZZ_XCFLAGS += -fno-math-errno
$(FUZZ_COV_DIR)/obj/$(MONOCYPHER_DIR)/%.o: FUZZ_COV_CFLAGS := $(CSTD) -O0 -g -w

$(FUZZ_COV_DIR)/obj/%.o: %.c | $(GEN_HEADERS)
	$(call fuzz_compile,$(FUZZ_COV_CFLAGS))

define fuzz_cov_target
$(FUZZ_COV_DIR)/$(1): $(patsubst %.c,$(FUZZ_COV_DIR)/obj/%.o,$(FUZZ_SRCS_$(1)) $(FUZZ_LINKED_$(1)))
	@mkdir -p $$(@D)
	$$(FUZZ_CC) -fsanitize=fuzzer -fprofile-instr-generate -o $$@ $$^ $$(LDLIBS)
endef
$(foreach t,$(FUZZ_TARGETS),$(eval $(call fuzz_cov_target,$(t))))

# One target's replay and report (a shell fragment): the corpus folder, then the regression
# inputs (libFuzzer takes folders or files, not both), each run appending to one profile.
fuzz_cov_regressions = $(filter-out %/open-%,$(wildcard $(FUZZ_SRC)/regressions/$(1)/*))
fuzz_cov_run = rm -f $(FUZZ_COV_DIR)/$(1)-*.profraw && \
    LLVM_PROFILE_FILE=$(FUZZ_COV_DIR)/$(1)-corpus.profraw $(FUZZ_COV_DIR)/$(1) -runs=0 $(FUZZ_SRC)/corpus/$(1) \
        > $(FUZZ_COV_DIR)/$(1).log 2>&1 && \
    $(if $(call fuzz_cov_regressions,$(1)),LLVM_PROFILE_FILE=$(FUZZ_COV_DIR)/$(1)-regressions.profraw \
        $(FUZZ_COV_DIR)/$(1) $(call fuzz_cov_regressions,$(1)) >> $(FUZZ_COV_DIR)/$(1).log 2>&1 &&) \
    llvm-profdata merge -sparse -o $(FUZZ_COV_DIR)/$(1).profdata $(FUZZ_COV_DIR)/$(1)-*.profraw && \
    echo "== $(1): $(words $(wildcard $(FUZZ_SRC)/corpus/$(1)/*)) corpus and \
        $(words $(call fuzz_cov_regressions,$(1))) regression inputs" && \
    llvm-cov report $(FUZZ_COV_DIR)/$(1) -instr-profile=$(FUZZ_COV_DIR)/$(1).profdata $(FUZZ_AIM_$(1)) \
    || { echo "fuzz-cov: $(1) failed, see $(FUZZ_COV_DIR)/$(1).log" >&2; exit 1; }

## fuzz-cov: line coverage of the code under test when the committed corpus and regressions are replayed
fuzz-cov: $(addprefix $(FUZZ_COV_DIR)/,$(FUZZ_TARGETS))
	@$(foreach t,$(FUZZ_TARGETS),$(call fuzz_cov_run,$(t));)

.PHONY: fuzz fuzz-bins fuzz-merge test-fuzz fuzz-cov

fuzz-bins: $(FUZZ_BINS)

## fuzz: run every fuzz target FUZZ_SECONDS (default 60, or FUZZ_RUNS executions) on its corpus; findings in build/fuzz/artifacts
fuzz: $(FUZZ_BINS)
	@FUZZ_RUNS=$(FUZZ_RUNS) $(FUZZ_SRC)/fuzz-run fuzz $(FUZZ_SECONDS) $(FUZZ_DIR) $(FUZZ_SPECS)

## fuzz-merge: minimize the committed corpus together with what make fuzz found (-merge=1)
fuzz-merge: $(FUZZ_BINS)
	@$(FUZZ_SRC)/fuzz-run merge 0 $(FUZZ_DIR) $(FUZZ_SPECS)

## test-fuzz: replay the committed corpus and regressions, then fuzz each target FUZZ_TEST_SECONDS (5)
test-fuzz: $(FUZZ_BINS)
	@$(FUZZ_SRC)/fuzz-run test $(FUZZ_TEST_SECONDS) $(FUZZ_DIR) $(FUZZ_SPECS)
TEST_TARGETS += test-fuzz
