# Peer avoidance (firmware/core/tsc_safety, tsc_peers): filter and neighbour-table unit test.
$(eval $(call unit_test,test_safety,tests/unit/test_safety.c firmware/core/tsc_safety.c firmware/core/tsc_proj2.c firmware/core/tsc_peers.c firmware/core/tsc_reg.c))
