# tests/valgrind/: host programs under valgrind memcheck (tests/valgrind/README.md).
#
# Hook for other host programs: append the binary to MEMCHECK_PROGRAMS (built first) and a
# case script to MEMCHECK_CASES; the script is sourced by tests/valgrind/memcheck-run and calls
#   memcheck NAME EXPECTED_EXIT [--stdin FILE] PROGRAM ARGS...
# with $MEMCHECK_BUILD (the build folder), $MEMCHECK_DATA (tests/valgrind) and $MEMCHECK_TMP
# (a scratch folder) set. E.g. for the dispatcher, in its own fragment:
#   MEMCHECK_PROGRAMS += $(BUILD)/host/tsc-dispatch
#   MEMCHECK_CASES += host/dispatch/memcheck.sh
MEMCHECK_PROGRAMS += $(BUILD)/host/tsc-plan $(BUILD)/tests/codec_cli $(BUILD)/host/tsc-sim $(BUILD)/host/tsc-dispatch
MEMCHECK_CASES += tests/valgrind/plan.sh tests/valgrind/codec.sh tests/valgrind/dispatch.sh

.PHONY: test-valgrind

## test-valgrind: tsc-plan and the codec CLI (and MEMCHECK_PROGRAMS) clean under valgrind memcheck
test-valgrind: $(MEMCHECK_PROGRAMS)
	@tests/valgrind/memcheck-run $(BUILD) $(MEMCHECK_CASES)
LONG_TARGETS += test-valgrind
