# tests/fault/: the fault-injecting CAN bridge, its Check test, sanitized builds of the SIL
# robot and the dispatcher, and the fault scenarios (tests/fault/README.md). Read after
# firmware/ and host/ (their source lists are defined here) and before tests/valgrind.mk.
FAULT_CORE_SRCS := tests/fault/tsc_fault.c $(PROTO_SRCS)
FAULT_BRIDGE_SRCS := tests/fault/can_bridge.c $(FAULT_CORE_SRCS) $(CAN_LINUX_SRCS) $(CLI_SRCS)
FAULT_BRIDGE := $(BUILD)/tests/tsc-can-bridge

$(eval $(call program,$(FAULT_BRIDGE),$(FAULT_BRIDGE_SRCS)))
$(eval $(call unit_test,test_fault,tests/fault/test_fault.c $(FAULT_CORE_SRCS)))

# valgrind memcheck of the bridge (tests/valgrind/README.md); this fragment sorts before
# tests/valgrind.mk, which takes the lists as prerequisites.
MEMCHECK_PROGRAMS += $(FAULT_BRIDGE)
MEMCHECK_CASES += tests/fault/memcheck.sh


$(eval $(call san_program,$(BUILD)/san/firmware/tsc-robot-sil,$(SIL_ROBOT_SRCS)))
$(eval $(call san_program,$(BUILD)/san/host/tsc-dispatch,$(TSC_DISPATCH_SRCS),-pthread $(SODIUM_LIBS)))
$(eval $(call san_program,$(BUILD)/san/tests/tsc-can-bridge,$(FAULT_BRIDGE_SRCS)))

.PHONY: san-programs test-fault test-fault-long fault-figures

## san-programs: tsc-robot-sil, tsc-dispatch and tsc-can-bridge under ASan+UBSan, in build/san/
san-programs: $(SAN_PROGRAMS)

## test-fault: bad input on every command line (native), then the fault scenarios through tsc-can-bridge on two vcan buses
test-fault: $(FAULT_BRIDGE) $(BUILD)/firmware/tsc-robot-sil $(TSC_DISPATCH) $(BUILD)/host/tsc-plan
	@mkdir -p $(OUT)/test-fault
	$(PY) -m pytest -q -p no:cacheprovider tests/fault/test_fault_inputs.py
	tools/vcan-run --buses 2 --rw $(OUT)/test-fault -- $(PY) -m pytest -q -p no:cacheprovider tests/fault \
	    $(addprefix --ignore=,tests/fault/test_fault_inputs.py $(FAULT_LONG))
TEST_TARGETS += test-fault

## test-fault-long: the long scenarios (junk at half the bus capacity; restarts under junk; the sanitized fleet), part of make test-long
FAULT_LONG := tests/fault/test_fault_junk.py tests/fault/test_fault_restart.py tests/fault/test_fault_san.py
test-fault-long: $(FAULT_BRIDGE) $(SAN_PROGRAMS) $(BUILD)/firmware/tsc-robot-sil $(TSC_DISPATCH) $(BUILD)/host/tsc-plan
	@mkdir -p $(OUT)/test-fault
	tools/vcan-run --buses 2 --rw $(OUT)/test-fault -- $(PY) -m pytest -q -p no:cacheprovider $(FAULT_LONG)
LONG_TARGETS += test-fault-long

## fault-figures: the figures of the last test-fault and fuzz runs as Markdown (for tests/fault/RELIABILITY.md)
fault-figures:
	@$(PY) tests/fault/figures.py $(OUT)/test-fault/results $(BUILD)/fuzz/logs
