# Firmware core library: every module of firmware/core (regulator, odometry, queue, node).
FW_CORE_SRCS := $(sort $(wildcard firmware/core/*.c))

$(eval $(call unit_test,test_node,tests/unit/test_node.c $(FW_CORE_SRCS) $(PROTO_SRCS)))
$(eval $(call unit_test,test_node_sec,tests/unit/test_node_sec.c $(FW_CORE_SRCS) $(PROTO_SRCS)))
