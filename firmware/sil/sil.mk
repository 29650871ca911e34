# The SIL robot: firmware core + robot loop + Linux port + plant, one robot per process.
SIL_ROBOT_SRCS := firmware/sil/robot_sil.c firmware/sil/tsc_plant.c $(FW_ROBOT_SRCS) $(FW_LINUX_SRCS) \
                  $(FW_CORE_SRCS) $(KOBUKI_SRCS) $(PROTO_SRCS) $(KEYFILE_SRCS)
$(eval $(call program,$(BUILD)/firmware/tsc-robot-sil,$(SIL_ROBOT_SRCS)))

$(eval $(call unit_test,test_robot,tests/unit/test_robot.c firmware/sil/tsc_plant.c $(FW_ROBOT_SRCS) \
                                   $(FW_CORE_SRCS) $(KOBUKI_SRCS) $(PROTO_SRCS)))
