# Virtual-CAN runner (tools/vcan-run, tools/vcan/README.md): its self-test and measurements.
LONG_TARGETS += test-vcan
BENCH_TARGETS += bench-vcan
.PHONY: test-vcan bench-vcan

## test-vcan: self-test of tools/vcan-run: exit status, stdio, cwd/env, --rw, cansend/candump, python-can, timeout
test-vcan:
	@tools/vcan-run --prepare
	@$(PY) -m pytest -q -p no:cacheprovider tests/vcan

## bench-vcan: guest boot time, python-can round trip, CPU cost and -smp 1 vs 2 (a few minutes)
bench-vcan:
	@tools/vcan-run --prepare
	@$(PY) tools/vcan/bench.py
