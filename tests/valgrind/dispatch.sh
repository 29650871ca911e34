# tsc-dispatch and tsc-sim under memcheck (sourced by memcheck-run). The Kobuki profile refuses
# robots.csv's 0.6-0.8 m/s robots (no turning authority): that refusal is a case too. tsc-sim runs the
# dispatcher core and every robot's firmware in process, so whole deployments are checked
# here without a bus; tsc-dispatch's own edges are checked on their refusals (this kernel has
# no SocketCAN: its runs on a bus are in tests/sil/test_dispatch.py).
sim=$MEMCHECK_BUILD/host/tsc-sim
dispatch=$MEMCHECK_BUILD/host/tsc-dispatch
d=$MEMCHECK_DATA
memcheck sim-direct 0 "$sim" --clients "$d/clients.csv" --robots "$d/robots.csv" --profile unicycle \
    --out "$MEMCHECK_TMP/sim-direct" --quiet
memcheck sim-paper 0 "$sim" --clients "$d/clients_w.csv" --robots "$d/robots.csv" --profile unicycle \
    --mode paper --quiet
memcheck sim-kobuki-refuses-0.6-m-s 2 "$sim" --clients "$d/clients.csv" --robots "$d/robots.csv" \
    --noise 0.02,0.01,0.001 --quiet
memcheck sim-bad-clients 2 "$sim" --clients "$d/bad_clients.csv" --robots "$d/robots.csv" --quiet
memcheck dispatch-help 0 "$dispatch" --help
memcheck dispatch-no-args 2 "$dispatch"
memcheck dispatch-bad-clients 2 "$dispatch" --can vcan0 --clients "$d/bad_clients.csv" --robots 2
memcheck dispatch-zero-robots 2 "$dispatch" --can vcan0 --clients "$d/clients.csv" --robots 0
memcheck dispatch-missing-interface 1 "$dispatch" --can nosuchcan0 --clients "$d/clients.csv" --robots 2
