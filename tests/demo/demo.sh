#!/usr/bin/env bash
# make demo: the paper's Fig. 4 (direct and paper mode) and Fig. 6 (two Kobukis) end to end:
# SIL robots and tsc-dispatch on a real vcan bus (tools/vcan-run: natively, or in the QEMU
# guest), then a deployment.png per run (tsc-plot) and a table. Results in out/demo/<run>/.
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${TSC_DEMO_OUT:-out/demo}
PY=.venv/bin/python
t0=$(date +%s.%N)
rm -rf "$OUT"
mkdir -p "$OUT"
tools/vcan-run -q --rw "$OUT" -- tests/demo/demo_runs.sh "$OUT" ${TSC_DEMO_INSECURE:+--insecure}
t1=$(date +%s.%N)
if [ -x .venv/bin/tsc-plot ]; then
    PLOT=(.venv/bin/tsc-plot)
else
    PLOT=("$PY" -m tsc_tools.plot) # the same tool before its entry point is installed
fi
for run in fig4-direct fig4-paper fig6-kobuki; do
    "${PLOT[@]}" "$OUT/$run" -o "$OUT/$run/deployment.png" >/dev/null
done
"$PY" tests/demo/table.py "$OUT" fig4-direct fig4-paper fig6-kobuki
printf 'make demo: %.0f s wall (runs on virtual CAN %.0f s, plots and table %.0f s); results in %s/\n' \
    "$(echo "$(date +%s.%N) - $t0" | bc)" "$(echo "$t1 - $t0" | bc)" "$(echo "$(date +%s.%N) - $t1" | bc)" "$OUT"
