# Processor-in-the-loop: read right after firmware/port/mcu/mcu.mk, whose cross toolchain
# variables and source lists it uses.
#
#   pil-gen      host: scripted scenario in closed loop with the plant -> input trace + outputs
#   pil-replay   host build and Cortex-M4F build (QEMU mps2-an386, semihosting) of one
#                source: the robot loop open loop on the trace -> outputs
#   pil-compare  outputs against outputs (exact, or within one LSB of the wire scaling)

PIL_COMMON_SRCS := tests/pil/pil_trace.c tests/pil/pil_port.c

PIL_GEN     := $(BUILD)/tests/pil-gen
PIL_REPLAY  := $(BUILD)/tests/pil-replay
PIL_COMPARE := $(BUILD)/tests/pil-compare
$(eval $(call program,$(PIL_GEN),tests/pil/pil_gen.c firmware/sil/tsc_plant.c $(PIL_COMMON_SRCS) $(MCU_FW_SRCS)))
$(eval $(call program,$(PIL_REPLAY),tests/pil/pil_replay.c tests/pil/pil_board_host.c $(PIL_COMMON_SRCS) $(MCU_FW_SRCS)))
$(eval $(call program,$(PIL_COMPARE),tests/pil/pil_compare.c tests/pil/pil_trace.c $(KOBUKI_SRCS) $(PROTO_SRCS)))

# Cortex-M4F images for QEMU's mps2-an386: newlib-nano stdio over semihosting (rdimon).
PIL_AN386_LD := tests/pil/an386.ld
PIL_AN386_LDFLAGS := $(MCU_LDFLAGS) --specs=nano.specs --specs=rdimon.specs -T $(PIL_AN386_LD)
PIL_M4_REPLAY := $(BUILD)/mcu/pil-replay-an386.elf
PIL_M4_REGCOST := $(BUILD)/mcu/pil-regcost-an386.elf
PIL_M4_SECCOST := $(BUILD)/mcu/pil-seccost-an386.elf

$(PIL_M4_REPLAY): $(call mcu_objs,tests/pil/pil_replay.c tests/pil/an386_startup.c $(PIL_COMMON_SRCS) $(MCU_FW_SRCS)) $(PIL_AN386_LD)
	@mkdir -p $(@D)
	$(MCU_CC) $(PIL_AN386_LDFLAGS) -o $@ $(filter %.o,$^) -lm

$(PIL_M4_REGCOST): $(call mcu_objs,tests/pil/pil_regcost.c tests/pil/an386_startup.c $(MCU_FW_SRCS)) $(PIL_AN386_LD)
	@mkdir -p $(@D)
	$(MCU_CC) $(PIL_AN386_LDFLAGS) -o $@ $(filter %.o,$^) -lm

$(PIL_M4_SECCOST): $(call mcu_objs,tests/pil/pil_seccost.c tests/pil/an386_startup.c $(PROTO_SRCS)) $(PIL_AN386_LD)
	@mkdir -p $(@D)
	$(MCU_CC) $(PIL_AN386_LDFLAGS) -o $@ $(filter %.o,$^) -lm

# qemu-system-arm running an mps2-an386 image: $(call pil_qemu,ELF,ARGS...) with the
# semihosting command line "pil ARGS" (paths relative to the repository root, no spaces).
PIL_QEMU_TIMEOUT ?= 300
pil_empty :=
pil_space := $(pil_empty) $(pil_empty)
pil_comma := ,
pil_args = arg=pil$(if $(strip $(1)),$(pil_comma)arg=$(subst $(pil_space),$(pil_comma)arg=,$(strip $(1))))
pil_qemu = timeout $(PIL_QEMU_TIMEOUT) qemu-system-arm -machine mps2-an386 -nographic -monitor none \
    -serial none -semihosting-config enable=on,target=native,$(call pil_args,$(2)) -kernel $(1)

PIL_OUT := $(OUT)/pil
.PHONY: test-pil bench-mcu-reg bench-mcu-sec
## test-pil: PIL: trace from a closed-loop scenario; host and Cortex-M4F (QEMU) replays must agree
test-pil: $(PIL_GEN) $(PIL_REPLAY) $(PIL_COMPARE) $(PIL_M4_REPLAY)
	@mkdir -p $(PIL_OUT)
	@$(PIL_GEN) $(PIL_OUT)/trace.txt $(PIL_OUT)/closed-loop.txt
	@$(PIL_REPLAY) $(PIL_OUT)/trace.txt $(PIL_OUT)/host.txt
	@$(PIL_COMPARE) --exact $(PIL_OUT)/closed-loop.txt $(PIL_OUT)/host.txt
	@$(call pil_qemu,$(PIL_M4_REPLAY),$(PIL_OUT)/trace.txt $(PIL_OUT)/m4.txt)
	@$(PIL_COMPARE) $(PIL_OUT)/host.txt $(PIL_OUT)/m4.txt

## bench-mcu-reg: instructions and estimated cycles on the Cortex-M4F build of one tsc_reg_step, and of
## the regulator plus the safety filter with a full neighbour table (pil_regcost.c's control_step)
bench-mcu-reg: $(PIL_M4_REGCOST)
	@mkdir -p $(PIL_OUT)
	@$(call pil_qemu,$(PIL_M4_REGCOST),) -singlestep -d exec,nochain -D $(PIL_OUT)/regcost-exec.log
	@$(PY) tests/pil/regcost.py $(PIL_M4_REGCOST) $(PIL_OUT)/regcost-exec.log tsc_reg_step cold
	@$(PY) tests/pil/regcost.py $(PIL_M4_REGCOST) $(PIL_OUT)/regcost-exec.log control_step_fleet warm
	@$(PY) tests/pil/regcost.py $(PIL_M4_REGCOST) $(PIL_OUT)/regcost-exec.log control_step_jam report
	@rm -f $(PIL_OUT)/regcost-exec.log
BENCH_TARGETS += bench-mcu-reg

## bench-mcu-sec: instructions and estimated cycles on the Cortex-M4F build of verifying one frame
## (tsc_sec_rx of the authenticator of a held command), receiving a forged one (two to four MACs:
## the worst case), and sealing one
# A step at the default 100 Hz reads up to 16 authenticators (tsc_node_rx_max): each may take a
# 16th of the 10 ms period.
SEC_FRAME_BUDGET_US := 625
bench-mcu-sec: $(PIL_M4_SECCOST)
	@mkdir -p $(PIL_OUT)
	@$(call pil_qemu,$(PIL_M4_SECCOST),) -singlestep -d exec,nochain -D $(PIL_OUT)/seccost-exec.log
	@$(PY) tests/pil/regcost.py $(PIL_M4_SECCOST) $(PIL_OUT)/seccost-exec.log verify_frame warm $(SEC_FRAME_BUDGET_US)
	@$(PY) tests/pil/regcost.py $(PIL_M4_SECCOST) $(PIL_OUT)/seccost-exec.log refuse_frame warm $(SEC_FRAME_BUDGET_US)
	@$(PY) tests/pil/regcost.py $(PIL_M4_SECCOST) $(PIL_OUT)/seccost-exec.log refuse_worst warm $(SEC_FRAME_BUDGET_US)
	@$(PY) tests/pil/regcost.py $(PIL_M4_SECCOST) $(PIL_OUT)/seccost-exec.log seal_frame warm $(SEC_FRAME_BUDGET_US)
	@rm -f $(PIL_OUT)/seccost-exec.log
BENCH_TARGETS += bench-mcu-sec
