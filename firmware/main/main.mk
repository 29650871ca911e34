# The targets' entry points. The Linux robot, tsc-robot-sil: firmware core + robot loop +
# Linux port + the plant in process, behind a pty, or a real Kobuki on a serial port; one
# robot per process. (The STM32F407 image's main is built by firmware/port/mcu/mcu.mk.)
SIL_ROBOT_SRCS := firmware/main/tsc_robot_linux.c $(PLANT_SRCS) $(FW_ROBOT_SRCS) $(FW_LINUX_SRCS) \
                  $(FW_CORE_SRCS) $(KOBUKI_SRCS) $(PROTO_SRCS) $(KEYFILE_SRCS)
$(eval $(call program,$(BUILD)/firmware/tsc-robot-sil,$(SIL_ROBOT_SRCS)))
