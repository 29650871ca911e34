# In-process closed-loop simulator: the dispatcher core and the robots' firmware on
# simulated bases over an in-memory bus; tsc-sim; the evaluation built on it (tests/eval).
#
# The robot side is linked as the SIL robot links it (firmware/sil/sil.mk), the dispatcher
# core as tsc-dispatch links it (host/dispatch/dispatch.mk), both read before this fragment.
SIM_ROBOT_SRCS := host/sim/tsc_sim_rig.c firmware/sil/tsc_plant.c $(FW_ROBOT_SRCS) $(FW_CORE_SRCS) \
                  $(KOBUKI_SRCS)
TSC_SIM_SRCS := host/sim/tsc_sim.c $(SIM_ROBOT_SRCS) $(TSC_DISPATCH_CORE_SRCS)
TSC_SIM := $(BUILD)/host/tsc-sim

$(eval $(call program,$(TSC_SIM),$(TSC_SIM_SRCS) $(KEYFILE_SRCS) $(CLI_SRCS) host/sim/tsc_sim_main.c))

