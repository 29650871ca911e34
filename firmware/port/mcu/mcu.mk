# Cortex-M4F cross build: the STM32F407 robot controller image (`make cross`), its
# image checks, and the processor-in-the-loop test (tests/pil/pil.mk) in `make test`.
# Read after firmware/robot and firmware/sil: uses the proto, core, kobuki and robot lists.

MCU_CC      := arm-none-eabi-gcc
MCU_SIZE    := arm-none-eabi-size
MCU_OBJCOPY := arm-none-eabi-objcopy
MCU_ARCH    := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
MCU_OPT     ?= -Os
MCU_CFLAGS  := $(CSTD) $(WARN) $(MCU_OPT) -g $(MCU_ARCH) -ffunction-sections -fdata-sections \
               -fno-math-errno -fstack-usage
# No message or signal names in the image (TSC_CODEC_NO_NAMES, proto/tsc_codec.h): 1.6 KB.
MCU_CPPFLAGS := $(FIRMWARE_INC) -I$(MONOCYPHER_DIR) -DTSC_CODEC_NO_NAMES
MCU_LDFLAGS := $(MCU_ARCH) -nostartfiles -Wl,--gc-sections
MCU_NODE_ID ?= 1
MCU_FLASH_BUDGET := 65536
MCU_RAM_BUDGET   := 12288

MCU_OBJ := $(BUILD)/mcu/obj
mcu_objs = $(patsubst %.c,$(MCU_OBJ)/%.o,$(1))
# The loop's hot path (the safety filter's per-peer loop) is compiled for speed, the rest for size.
MCU_HOT_SRCS := firmware/core/tsc_safety.c
$(call mcu_objs,$(MCU_HOT_SRCS)): MCU_XCFLAGS += -O2
$(MCU_OBJ)/$(MONOCYPHER_DIR)/%.o: MCU_CFLAGS := $(CSTD) $(MCU_OPT) -g $(MCU_ARCH) -ffunction-sections \
                                              -fdata-sections -fstack-usage -w

$(MCU_OBJ)/%.o: %.c | $(GEN_HEADERS)
	@mkdir -p $(@D)
	$(MCU_CC) $(MCU_CPPFLAGS) $(MCU_CFLAGS) $(MCU_XCFLAGS) -MMD -MP -c $< -o $@

# The firmware both Cortex-M4 images run, compiled once: what the PIL holds against the host.
MCU_FW_SRCS := $(FW_CORE_SRCS) $(KOBUKI_SRCS) $(PROTO_SRCS) $(FW_ROBOT_SRCS)
MCU_PORT_SRCS := $(sort $(wildcard firmware/port/mcu/*.c))
# The entry point: every target's main lives in firmware/main/.
MCU_MAIN_SRC := firmware/main/tsc_mcu_main.c

# The node id is compiled into the main; a stamp rebuilds it when MCU_NODE_ID changes.
MCU_NODE_STAMP := $(BUILD)/mcu/node-id-$(MCU_NODE_ID)$(if $(MCU_INSECURE),-insecure).stamp
$(MCU_NODE_STAMP):
	@mkdir -p $(@D)
	@rm -f $(BUILD)/mcu/node-id-*.stamp
	@touch $@
$(call mcu_objs,$(MCU_MAIN_SRC)): MCU_XCFLAGS += -DTSC_MCU_NODE_ID=$(MCU_NODE_ID)
$(call mcu_objs,$(MCU_MAIN_SRC)): $(MCU_NODE_STAMP)
# MCU_INSECURE=1: an image that runs without a key page (and announces it); not for the field.
MCU_INSECURE ?=
ifneq ($(MCU_INSECURE),)
$(call mcu_objs,$(MCU_MAIN_SRC)): MCU_XCFLAGS += -DTSC_MCU_INSECURE
endif

MCU_ELF := $(BUILD)/mcu/tsc-robot-stm32f4.elf
MCU_BIN := $(BUILD)/mcu/tsc-robot-stm32f4.bin
MCU_LD  := firmware/port/mcu/stm32f407.ld

# newlib-nano for memcpy/memset and libm for sinf/atan2f/...; no syscalls are linked, so any
# stdio or heap use fails the link.
$(MCU_ELF): $(call mcu_objs,$(MCU_MAIN_SRC) $(MCU_PORT_SRCS) $(MCU_FW_SRCS)) $(MCU_LD)
	@mkdir -p $(@D)
	$(MCU_CC) $(MCU_LDFLAGS) --specs=nano.specs -T $(MCU_LD) -Wl,-Map=$(@:.elf=.map) -o $@ \
	    $(filter %.o,$^) -lm

$(MCU_BIN): $(MCU_ELF)
	$(MCU_OBJCOPY) -O binary $< $@

# Host tests of the drivers and the loop timer against RAM copies of their registers.
MCU_DRIVER_TEST_SRCS := firmware/port/mcu/test/test_mcu_drivers.c firmware/port/mcu/tsc_bxcan.c \
                        firmware/port/mcu/tsc_usart.c firmware/port/mcu/tsc_mcu_loop_timer.c
$(eval $(call unit_test,test_mcu_drivers,$(MCU_DRIVER_TEST_SRCS)))
$(eval $(call unit_test,test_mcu_keys,firmware/port/mcu/test/test_mcu_keys.c firmware/port/mcu/tsc_mcu_keys.c \
                                      $(PROTO_SRCS)))
$(BUILD)/obj/firmware/port/mcu/%.o $(BUILD)/san/obj/firmware/port/mcu/%.o: XCFLAGS += -DTSC_F4_FAKE_PERIPHERALS
$(BUILD)/obj/firmware/port/mcu/test/%.o $(BUILD)/san/obj/firmware/port/mcu/test/%.o: XCFLAGS += $(CHECK_CFLAGS)


.PHONY: mcu-image mcu-check test-mcu provision
## provision: robot MCU_NODE_ID's key page from KEY_FILE (the fleet key) into build/mcu/keys-node<N>.bin,
## for flash sector 4 (0x08010000); the image never holds a key
provision: | $(PY)
	@test -n "$(KEY_FILE)" || { echo "make provision: give KEY_FILE=FILE (the fleet key file)" >&2; exit 2; }
	@mkdir -p $(BUILD)/mcu
	@$(VENV)/bin/tsc-key provision --node $(MCU_NODE_ID) --key-file $(KEY_FILE) --out $(BUILD)/mcu/keys-node$(MCU_NODE_ID).bin
	@echo "make provision: flash it with: st-flash write $(BUILD)/mcu/keys-node$(MCU_NODE_ID).bin 0x08010000"
## mcu-image: the STM32F407 image (build/mcu/tsc-robot-stm32f4.elf/.bin), its size against the budget
mcu-image: $(MCU_BIN)
	@$(MCU_SIZE) $(MCU_ELF)
	@$(PY) firmware/port/mcu/check_image.py budget $(MCU_ELF) $(MCU_FLASH_BUDGET) $(MCU_RAM_BUDGET)
CROSS_TARGETS += mcu-image

# The symbol check must also flag an image that has stdio and a heap: the PIL image has both.
## mcu-check: the image has no heap or stdio, no double-precision math, and its vectors in place
mcu-check: mcu-image
	@$(PY) firmware/port/mcu/check_image.py symbols $(MCU_ELF)
	@$(PY) firmware/port/mcu/check_image.py vectors $(MCU_ELF)
	@# tests/pil/pil.mk, read after this fragment, defines the PIL image: built from the recipe.
	@$(MAKE) --no-print-directory $(PIL_M4_REPLAY)
	@out=$$($(PY) firmware/port/mcu/check_image.py symbols $(PIL_M4_REPLAY)); \
	  case "$$out" in "mcu image symbols: heap/stdio: none"*|"") \
	    echo "mcu-check: the symbol check missed stdio/heap in $(PIL_M4_REPLAY)" >&2; exit 1;; esac; \
	  echo "mcu-check: the symbol check flags the stdio and heap of $(PIL_M4_REPLAY), as it must"

## test-mcu: image checks, then the processor-in-the-loop equivalence test
test-mcu: mcu-check test-pil
TEST_TARGETS += test-mcu
