# Regulator and relaxed-Dubins bound: unit test and benchmark.
REG_SRCS := firmware/core/tsc_reg.c firmware/core/tsc_dubins.c
REG_SIM_SRCS := tests/bench/reg/reg_sim.c

$(eval $(call unit_test,test_reg,tests/unit/test_reg.c $(REG_SIM_SRCS) $(REG_SRCS)))
$(eval $(call program,$(BUILD)/bench/bench_reg,tests/bench/reg/bench_reg.c $(REG_SIM_SRCS) $(REG_SRCS)))

BENCH_TARGETS += bench-reg
.PHONY: bench-reg
## bench-reg: paper's eq. 16 vs the fixed-time regulator: arrival and path / relaxed-Dubins bound
bench-reg: $(BUILD)/bench/bench_reg
	@$(BUILD)/bench/bench_reg
