# tsc-plan under memcheck: every method, --out, and each kind of refusal (sourced by memcheck-run).
plan=$MEMCHECK_BUILD/host/tsc-plan
d=$MEMCHECK_DATA
memcheck plan-paper 0 "$plan" --clients "$d/clients.csv" --robots "$d/robots.csv" --method paper
memcheck plan-exact 0 "$plan" --clients "$d/clients_w.csv" --robots "$d/robots.csv" --method exact
memcheck plan-global 0 "$plan" --clients "$d/clients.csv" --robots "$d/robots.csv" --method global \
    --restarts 3 --seed 7 --max-iter 50
memcheck plan-out 0 "$plan" --clients "$d/clients.csv" --robots "$d/robots.csv" --restarts 2 \
    --out "$MEMCHECK_TMP/plan.json"
memcheck plan-certify 0 "$plan" --clients "$d/clients_w.csv" --robots "$d/robots.csv" \
    --certify-seconds 2 --threads 2
memcheck plan-help 0 "$plan" --help
memcheck plan-no-args 2 "$plan"
memcheck plan-bad-method 2 "$plan" --clients "$d/clients.csv" --robots "$d/robots.csv" --method nope
memcheck plan-bad-number 2 "$plan" --clients "$d/clients.csv" --robots "$d/robots.csv" --restarts x
memcheck plan-missing-file 1 "$plan" --clients "$d/missing.csv" --robots "$d/robots.csv"
memcheck plan-bad-clients 1 "$plan" --clients "$d/bad_clients.csv" --robots "$d/robots.csv"
memcheck plan-duplicate-robots 1 "$plan" --clients "$d/clients.csv" --robots "$d/bad_robots.csv"
memcheck plan-unwritable-out 1 "$plan" --clients "$d/clients.csv" --robots "$d/robots.csv" \
    --out "$MEMCHECK_TMP/no-such-dir/plan.json"
