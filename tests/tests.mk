# tests/: phases of `make test` that are not Check binaries (those come from unit_test).

## test-python: pytest over tests/python (vectors, codec agreement, docs, tools)
test-python: $(BUILD)/tests/codec_cli $(BUILD)/host/tsc-sim
	$(PY) -m pytest -q -p no:cacheprovider tests/python
TEST_TARGETS += test-python

## test-sil: four SIL robots and a scripted python-can host on a real vcan bus (tools/vcan-run)
test-sil: $(BUILD)/firmware/tsc-robot-sil
	@mkdir -p $(OUT)/test-sil
	tools/vcan-run --rw $(OUT)/test-sil -- $(PY) -m pytest -q -p no:cacheprovider tests/sil/test_sil_fleet.py tests/sil/test_sil_robot.py \
	    tests/sil/test_sil_safety.py
TEST_TARGETS += test-sil

## test-sil-tools: tsc-send, tsc-log, tsc-monitor and tsc-replay against a SIL robot on vcan (each tool start costs about 13 s in the emulated guest), part of make test-long
test-sil-tools: $(BUILD)/firmware/tsc-robot-sil
	@mkdir -p $(OUT)/test-sil
	tools/vcan-run --rw $(OUT)/test-sil -- $(PY) -m pytest -q -p no:cacheprovider tests/sil/test_tools_sil.py
LONG_TARGETS += test-sil-tools
.PHONY: test-python test-sil test-sil-tools

# ---- make lint ------------------------------------------------------------------------
# Product C code (not tests, not the MCU port, which `make cross` compiles with its own
# toolchain) through clang as well, with the project's warnings plus prototype discipline.
LINT_C_SRCS := $(sort $(wildcard proto/*.c firmware/core/*.c firmware/kobuki/*.c firmware/robot/*.c \
                                 firmware/sil/*.c firmware/main/tsc_robot_linux.c firmware/port/linux/*.c host/*/*.c))
LINT_CLANG_FLAGS := $(CSTD) $(WARN) -Wmissing-prototypes -Wstrict-prototypes -Wcast-qual -fsyntax-only

## lint-c: clang -fsyntax-only over the product C code
lint-c: $(PROTO_GEN_H)
	@set -e; $(foreach f,$(LINT_C_SRCS) $(PROTO_GEN_C),clang $(CPPFLAGS) $(call layer_inc,$(f)) $(LINT_CLANG_FLAGS) $(f);) echo "lint-c: $(words $(LINT_C_SRCS) $(PROTO_GEN_C)) files clean under clang"

## lint-proto: the DBC loads strictly, the generator's rules hold, proto/README.md and tsc_fleet.dbc are fresh
lint-proto: | $(PY)
	$(PY) proto/gen_codec.py proto/tsc.dbc $(BUILD)/lint-gen
	$(PY) proto/dbc_doc.py proto/tsc.dbc proto/README.md --check
	$(PY) proto/gen_fleet_dbc.py proto/tsc.dbc proto/tsc_fleet.dbc --check
	@echo "lint-proto: DBC, proto/README.md and proto/tsc_fleet.dbc consistent"

## lint-py: every Python file compiles; every shell script parses
lint-py: | $(PY)
	@$(PY) -m compileall -q tools tests proto > /dev/null
	@for f in tools/deps.sh tools/deps.d/*.sh .ci/run $(wildcard tests/*/*.sh tests/fuzz/fuzz-run); do bash -n $$f; done
	@echo "lint-py: Python and shell sources parse"
## lint-layers: every #include follows the layer rule (the table in tests/lint/layers.py), transitively
lint-layers: $(PROTO_GEN_H)
	@python3 tests/lint/layers.py -I proto -I $(BUILD)/gen -I firmware -I host -I $(MONOCYPHER_DIR)

## lint-py-style: ruff (lint and format check) and mypy over tools/, configured in tools/pyproject.toml
lint-py-style: | $(PY)
	@$(VENV)/bin/ruff check --config tools/pyproject.toml tools
	@$(VENV)/bin/ruff format --config tools/pyproject.toml --check tools
	@$(VENV)/bin/mypy --config-file tools/pyproject.toml tools/tsc_tools tools/vcan
	@echo "lint-py-style: tools/ clean under ruff and mypy"

## lint-docs: Markdown links resolve, nothing refers outside the repository, each measured figure in one file
lint-docs:
	@python3 tests/lint/docs.py

LINT_TARGETS += lint-c lint-proto lint-py lint-layers lint-py-style lint-docs
.PHONY: lint-c lint-proto lint-py lint-layers lint-py-style lint-docs

# The throwaway fleet key of the tests on vcan (never committed: build/ is git-ignored).
TEST_KEY := $(BUILD)/test-fleet.key
$(TEST_KEY): | $(PY)
	@mkdir -p $(@D)
	@$(VENV)/bin/tsc-key generate $@
test-sil test-sil-tools test-dispatch test-fault test-fault-long test-interop: $(TEST_KEY)

## test-sec: the attack battery on vcan against a SIL robot and the dispatcher (a slice of it;
## make eval-sec runs the full count)
test-sec: $(BUILD)/firmware/tsc-robot-sil $(BUILD)/host/tsc-dispatch $(TEST_KEY)
	@mkdir -p $(OUT)/test-sec
	tools/vcan-run --rw $(OUT)/test-sec -- $(PY) -m pytest -q -s -p no:cacheprovider tests/sil/test_sec_attack.py
TEST_TARGETS += lint
LONG_TARGETS += test-sec

## eval-sec: the full attack battery on vcan (TSC_ATTACK_SCALE 3: over 10,000 attempts on the bus)
eval-sec: $(BUILD)/firmware/tsc-robot-sil $(BUILD)/host/tsc-dispatch $(TEST_KEY)
	@mkdir -p $(OUT)/eval-sec
	TSC_ATTACK_SCALE=3 TSC_SEC_OUT=$(OUT)/eval-sec tools/vcan-run --rw $(OUT)/eval-sec -- \
	    $(PY) -m pytest -q -s -p no:cacheprovider tests/sil/test_sec_attack.py
.PHONY: test-sec eval-sec
