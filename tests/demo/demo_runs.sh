#!/usr/bin/env bash
# The three demo runs on vcan0 (called by demo.sh inside tools/vcan-run). For each run: one
# tsc-robot-sil process per robot of the scenario, then tsc-dispatch --until-deployed with its
# logs in OUT/<run>/; the robots' exit lines (with their loop overrun counts) go to
# OUT/<run>/robots.log, their true poses to OUT/<run>/robot<id>.csv, the dispatcher's events
# to OUT/<run>/dispatch.log.
set -uo pipefail
OUT=$1
SCEN=tests/demo/scenarios
CAN=vcan0
# Simulated time runs 4x faster with 25 Hz robot loops: about 100 timer wake-ups per second
# per robot, which the QEMU guest keeps up with (a few loop overruns per robot per run).
SPEEDUP=4
LOOP_HZ=25
TIMING=(--speedup $SPEEDUP --loop-hz $LOOP_HZ --watchdog-ms 2000 --lost-timeout 3)
# Every run authenticates with a throwaway fleet key; `--insecure` (TSC_DEMO_INSECURE=1 make
# demo) runs without one, to compare.
if [ "${2:-}" = --insecure ]; then
    AUTH=(--insecure)
else
    KEY=$OUT/fleet.key
    [ -f "$KEY" ] || .venv/bin/tsc-key generate "$KEY" || exit 1
    AUTH=(--key-file "$KEY")
fi

run() { # NAME SCENARIO PROFILE MODE TITLE
    local name=$1 scen=$2 profile=$3 mode=$4 title=$5 dir=$OUT/$1 pids=() id x y th v rc
    mkdir -p "$dir"
    while IFS=, read -r id x y th v; do
        build/firmware/tsc-robot-sil --can $CAN --node "$id" --pose "$x,$y,$th" --speed "$v" --profile "$profile" \
            --omega-max 3.14159 --speedup $SPEEDUP --loop-hz $LOOP_HZ --traj "$dir/robot$id.csv" \
            "${AUTH[@]}" 2>>"$dir/robots.log" &
        pids+=($!)
    done < <(tail -n +2 "$SCEN/$scen-robots.csv")
    build/host/tsc-dispatch --can $CAN --clients "$SCEN/$scen-clients.csv" --robots-file "$SCEN/$scen-robots.csv" \
        --robots ${#pids[@]} --mode "$mode" --profile "$profile" "${TIMING[@]}" --until-deployed --timeout 300 \
        --scenario "$title" --log "$dir" "${AUTH[@]}" --quiet 2>"$dir/dispatch.log"
    rc=$?
    kill -INT "${pids[@]}" 2>/dev/null
    wait "${pids[@]}"
    if [ $rc -ne 0 ]; then
        echo "demo: $name failed (tsc-dispatch exit $rc):" >&2
        cat "$dir/dispatch.log" >&2
    fi
    return $rc
}

status=0
run fig4-direct fig4 unicycle direct "Fig. 4" || status=1
run fig4-paper fig4 unicycle paper "Fig. 4" || status=1
run fig6-kobuki fig6 kobuki direct "Fig. 6 (Kobuki)" || status=1
exit $status
