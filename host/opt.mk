# Optimizer library (host/opt), tsc-plan (host/plan), their unit tests and benchmarks.

# Reusable source lists (the dispatcher links TSC_OPT_SRCS and TSC_CSV_SRCS).
TSC_OPT_SRCS := host/opt/tsc_opt.c host/opt/tsc_opt_assign.c host/opt/tsc_opt_median.c \
                host/opt/tsc_opt_local.c host/opt/tsc_opt_global.c host/opt/tsc_opt_par.c \
                host/opt/tsc_opt_cert.c host/opt/tsc_opt_cert_price.c
TSC_CSV_SRCS := host/plan/tsc_csv.c
TSC_PLAN_SRCS := $(TSC_OPT_SRCS) $(TSC_CSV_SRCS) host/plan/tsc_plan_json.c host/plan/tsc_plan.c

# The optimizer's certificate solves its LP with CLP and its integer program with CBC (COIN-OR,
# tools/deps.sh) and prices on pthreads. The optimizer is linked into many programs (the
# dispatcher, the simulator, the tests, the evaluation), so the shared library list carries
# them, as-needed: a program that does not use them does not load them.
LDLIBS += -Wl,--as-needed $(shell pkg-config --libs cbc 2>/dev/null) -pthread -Wl,--no-as-needed

# sqrt inlines without errno; no fused multiply-add, so every kernel gives the same bits.
$(call objs,$(TSC_OPT_SRCS)) $(call san_objs,$(TSC_OPT_SRCS)): XCFLAGS += -fno-math-errno -ffp-contract=off

$(eval $(call program,$(BUILD)/host/tsc-plan,$(TSC_PLAN_SRCS) host/plan/tsc_plan_main.c))

$(eval $(call unit_test,test_opt,tests/unit/test_opt.c $(TSC_OPT_SRCS)))
$(eval $(call unit_test,test_opt_cert,tests/unit/test_opt_cert.c $(TSC_OPT_SRCS)))

$(eval $(call unit_test,test_opt_csv,tests/unit/test_opt_csv.c $(TSC_CSV_SRCS)))
$(eval $(call unit_test,test_opt_plan,tests/unit/test_opt_plan.c $(TSC_PLAN_SRCS)))

# Benchmarks: speed against scikit-learn's Lloyd, memory of tsc-plan, quality (make bench).
OPT_BENCH_DIR := $(BUILD)/bench/opt
$(eval $(call program,$(OPT_BENCH_DIR)/opt_speed,tests/bench/opt/opt_speed.c $(TSC_OPT_SRCS)))
$(eval $(call program,$(OPT_BENCH_DIR)/opt_quality,tests/bench/opt/opt_quality.c $(TSC_OPT_SRCS)))
$(eval $(call program,$(OPT_BENCH_DIR)/gen_clients,tests/bench/opt/gen_clients.c))
# the Fig. 5 instances of tests/eval (eval_base.c, its generator in tests/bench/reg)
$(eval $(call program,$(OPT_BENCH_DIR)/opt_cert,tests/bench/opt/opt_cert.c tests/eval/eval_base.c $(REG_SIM_SRCS) $(REG_SRCS) $(TSC_OPT_SRCS)))
$(call objs,tests/bench/opt/opt_cert.c): XCFLAGS += -Itests/eval

BENCH_TARGETS += bench-opt
.PHONY: bench-opt
## bench-opt: optimizer speed vs scikit-learn, tsc-plan memory at 10M clients, quality (200 seeds), certificates
bench-opt: $(BUILD)/host/tsc-plan $(OPT_BENCH_DIR)/opt_speed $(OPT_BENCH_DIR)/opt_quality $(OPT_BENCH_DIR)/gen_clients $(OPT_BENCH_DIR)/opt_cert
	env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE $(PY) tests/bench/opt/bench_opt.py --build $(BUILD) --out $(OUT)/bench/opt
