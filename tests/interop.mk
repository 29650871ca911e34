# tests/interop: the bus in tools that are not ours (stock DBC readers, MCAP, the browser on tsc-web).
INTEROP_OUT := $(OUT)/test-interop

## test-interop: the demo's three runs on vcan, then cantools/python-can/canmatrix, MCAP and tsc-web on their logs
test-interop: $(TSC_DISPATCH) $(BUILD)/firmware/tsc-robot-sil $(BUILD)/host/tsc-plan
	@rm -rf $(INTEROP_OUT)/demo && mkdir -p $(INTEROP_OUT)/demo
	tools/vcan-run -q --rw $(INTEROP_OUT)/demo -- tests/demo/demo_runs.sh $(INTEROP_OUT)/demo
	TSC_INTEROP_RUNS=$(INTEROP_OUT)/demo $(PY) -m pytest -q -p no:cacheprovider tests/interop
TEST_TARGETS += test-interop
.PHONY: test-interop
