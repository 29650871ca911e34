# Dispatcher: core library, tsc-dispatch, its Check test, virtual-CAN tests, make demo.
# Uses the optimizer's, the CSV reader's and the JSON writer's lists (host/opt/opt.mk).
TSC_DISPATCH_OPT_SRCS := $(TSC_OPT_SRCS) $(TSC_CSV_SRCS) $(TSC_JSON_SRCS)
TSC_DISPATCH_CORE_SRCS := host/dispatch/tsc_dispatch.c host/dispatch/tsc_dispatch_sec.c host/dispatch/tsc_dispatch_fleet.c host/dispatch/tsc_dispatch_plan.c host/dispatch/tsc_dispatch_link.c host/dispatch/tsc_dispatch_job.c \
                host/dispatch/tsc_dispatch_clients.c host/dispatch/tsc_dispatch_log.c host/dispatch/tsc_dispatch_term.c \
                host/traffic/tsc_traffic.c $(TSC_DISPATCH_OPT_SRCS) $(PROTO_SRCS)
TSC_DISPATCH := $(BUILD)/host/tsc-dispatch

# The dispatcher verifies and seals with libsodium (the robots with Monocypher).
TSC_DISPATCH_SRCS := $(filter-out $(PROTO_SRCS),$(TSC_DISPATCH_CORE_SRCS)) $(PROTO_HOST_SRCS) $(KEYFILE_SRCS) \
                     $(CAN_LINUX_SRCS) $(CLI_SRCS) host/dispatch/tsc_dispatch_cli.c \
                     host/dispatch/tsc_dispatch_files.c host/dispatch/tsc_dispatch_main.c
$(eval $(call program,$(TSC_DISPATCH),$(TSC_DISPATCH_SRCS),-pthread $(SODIUM_LIBS)))

# The Check test drives the core against in-process robots: the real firmware (node, robot
# loop, Kobuki driver) on the simulated base, frames passed in memory, no bus.
DISPATCH_TEST_ROBOT_SRCS := $(FW_CORE_SRCS) $(KOBUKI_SRCS) firmware/robot/tsc_robot.c firmware/sil/tsc_plant.c
$(eval $(call unit_test,test_dispatch,tests/unit/test_dispatch.c $(TSC_DISPATCH_CORE_SRCS) $(DISPATCH_TEST_ROBOT_SRCS)))
$(eval $(call unit_test,test_traffic,tests/unit/test_traffic.c host/traffic/tsc_traffic.c))

## test-dispatch: tsc-dispatch with SIL robots on a real vcan bus (tools/vcan-run)
test-dispatch: $(TSC_DISPATCH) $(BUILD)/firmware/tsc-robot-sil $(BUILD)/host/tsc-plan
	@mkdir -p $(OUT)/test-dispatch
	tools/vcan-run --rw $(OUT)/test-dispatch -- $(PY) -m pytest -q -p no:cacheprovider tests/sil/test_dispatch.py
TEST_TARGETS += test-dispatch

## demo-dispatch: the paper's Fig. 4 (direct and paper mode) and Fig. 6 runs, out/demo/
demo-dispatch: all
	tests/demo/demo.sh
DEMO_TARGETS += demo-dispatch
.PHONY: test-dispatch demo-dispatch
