# tests/interop: the bus in tools that are not ours (stock DBC readers, MCAP, the browser on tsc-web).
INTEROP_OUT := $(OUT)/test-interop

## test-interop: one guest: the demo's three runs, read by cantools/python-can/canmatrix, MCAP and tsc-web replays; then tsc-web and chromium on live SIL robots
test-interop: $(TSC_DISPATCH) $(BUILD)/firmware/tsc-robot-sil $(BUILD)/host/tsc-plan
	@rm -rf $(INTEROP_OUT) && mkdir -p $(INTEROP_OUT)
	TSC_INTEROP_OUT=$(INTEROP_OUT) $(PY) -m pytest -q -rP -p no:cacheprovider tests/interop
LONG_TARGETS += test-interop
.PHONY: test-interop
