# The plant (the simulated Kobuki and the ideal unicycle) and the robot loop's Check test.
PLANT_SRCS := firmware/sil/tsc_plant.c

$(eval $(call unit_test,test_robot,tests/unit/test_robot.c $(PLANT_SRCS) $(FW_ROBOT_SRCS) \
                                   $(FW_CORE_SRCS) $(KOBUKI_SRCS) $(PROTO_SRCS)))
