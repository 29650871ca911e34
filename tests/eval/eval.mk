# Evaluation: included by host/sim.mk, after every fragment it uses.
EVAL_DIR := $(BUILD)/eval
EVAL_BASE_SRCS := tests/eval/eval_base.c $(REG_SIM_SRCS) $(REG_SRCS)

$(eval $(call program,$(EVAL_DIR)/eval_opt,tests/eval/eval_opt.c $(EVAL_BASE_SRCS) $(TSC_OPT_SRCS)))
$(eval $(call program,$(EVAL_DIR)/eval_reg,tests/eval/eval_reg.c $(REG_SIM_SRCS) $(SIM_ROBOT_SRCS) $(PROTO_SRCS)))
$(eval $(call program,$(EVAL_DIR)/eval_deploy,$(sort tests/eval/eval_deploy.c $(EVAL_BASE_SRCS) $(TSC_SIM_SRCS))))

EVAL_BINS := $(EVAL_DIR)/eval_opt $(EVAL_DIR)/eval_reg $(EVAL_DIR)/eval_deploy $(TSC_SIM)

.PHONY: eval eval-safety bench-eval
## eval: the paper's results and ours, out/eval/ and tests/eval/RESULTS.md (a few minutes)
eval: $(EVAL_BINS)
	$(PY) tests/eval/eval.py --build $(BUILD) --out $(OUT)/eval --results tests/eval/RESULTS.md

## eval-safety: the safety run alone (100 deployments per setting, both ways), out/eval-safety/; exit 1 on a missed bar
eval-safety: $(EVAL_BINS)
	$(PY) tests/eval/eval.py --build $(BUILD) --out $(OUT)/eval-safety --only safety

BENCH_TARGETS += bench-eval
## bench-eval: the evaluation on fewer trials (the safety run included), out/bench/eval/ (seconds)
bench-eval: $(EVAL_BINS)
	$(PY) tests/eval/eval.py --build $(BUILD) --out $(OUT)/bench/eval --quick

# Check tests of host/sim and of the baselines (run by make test-unit, plain and sanitized).
$(eval $(call unit_test,test_sim,$(sort tests/eval/test_sim.c $(REG_SIM_SRCS) $(TSC_SIM_SRCS))))
$(eval $(call unit_test,test_fleet_safety,tests/eval/test_fleet_safety.c $(TSC_SIM_SRCS)))
$(eval $(call unit_test,test_eval_base,tests/eval/test_eval_base.c $(EVAL_BASE_SRCS) $(TSC_OPT_SRCS)))
