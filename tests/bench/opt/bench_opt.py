#!/usr/bin/env python3
"""make bench-opt: the optimizer's speed, memory and quality, with ratios measured in this run.

1. Speed: per-iteration time of `paper` and `exact` at 1,000,000 clients and 16 robots against
   scikit-learn's KMeans(algorithm="lloyd") on the same data and start centers. Both sides
   are timed as (time of a 25-iteration run - time of a 5-iteration run) / 20, best of 3, so
   input checks, copies and set-up cancel. Also `global` on 200 clients and 4 robots.
2. Memory: tsc-plan (default method) on 10,000,000 clients and 16 robots; its peak resident
   set against the CSV's size and against the bare coordinate arrays (16 bytes a client).
3. Quality: opt_quality on the paper's comparison setting (200 seeds, best of 1000 restarts).
4. Certificates: opt_cert on the Fig. 5 setting (50 clients, the paper's 4 robots) and on 200
   clients: time to a proof (or to the 2 s budget) and the gap, against global's own time on
   the same instances in the same run.

Prints a table and writes OUT/results.json. Exits non-zero only if a step fails to run."""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

N_SPEED, M_SPEED, K1, K2 = 1_000_000, 16, 5, 25
N_MEM, M_MEM = 10_000_000, 16
THREADS = os.cpu_count() or 1
CERT_SETS = [(50, 50, 1e-4), (50, 50, 1e-6), (200, 5, 1e-6)]  # clients, instances, proven gap
CERT_BUDGET_S = 2.0
# The Python prototype this method was designed on (HiGHS LP, the same pricing in Python).
PROTOTYPE = {50: "10 of 10 proven, 2.4-3.7 s each", 200: "4 of 5 proven, 24-75 s (about 11 s to 1 %)"}


from tsc_tools.cli import progress  # noqa: E402

def run_json(cmd):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def sklearn_per_iter_ms(X, C, threads=None):
    from sklearn.cluster import KMeans
    from threadpoolctl import threadpool_info, threadpool_limits

    def best(k):
        times = []
        for _ in range(3):
            km = KMeans(n_clusters=len(C), init=C, n_init=1, max_iter=k, tol=0.0,
                        algorithm="lloyd")
            t0 = time.perf_counter()
            km.fit(X)
            times.append(time.perf_counter() - t0)
            if km.n_iter_ != k:
                raise RuntimeError(f"sklearn stopped after {km.n_iter_} of {k} iterations")
        return min(times)

    with threadpool_limits(limits=threads):
        t1, t2 = best(K1), best(K2)
        pools = [f"{p['internal_api']}:{p['num_threads']}" for p in threadpool_info()]
    return 1e3 * (t2 - t1) / (K2 - K1), sorted(set(pools))


def speed(build, out):
    rng = np.random.default_rng(1)
    X = rng.uniform(0.0, 10.0, (N_SPEED, 2))
    C = rng.uniform(0.0, 10.0, (M_SPEED, 2))
    v = rng.uniform(0.5, 0.8, M_SPEED)
    path = os.path.join(out, "speed_data.bin")
    with open(path, "wb") as f:
        np.array([N_SPEED, M_SPEED], dtype="<u8").tofile(f)
        for a in (X[:, 0], X[:, 1], C[:, 0], C[:, 1], v):
            np.ascontiguousarray(a, dtype="<f8").tofile(f)
    ours = {r["method"]: r for r in run_json([os.path.join(build, "opt_speed"), "lloyd", path,
                                               str(K1), str(K2)])}
    par = {r["method"]: r for r in run_json([os.path.join(build, "opt_speed"), "lloyd", path,
                                              str(K1), str(K2), str(THREADS)])}
    sk_ms, pools = sklearn_per_iter_ms(X, C)
    sk1_ms, _ = sklearn_per_iter_ms(X, C, threads=1)
    os.remove(path)
    glob = run_json([os.path.join(build, "opt_speed"), "global", "200", "4", "21"])[0]
    glob_par = run_json([os.path.join(build, "opt_speed"), "global", "200", "4", "21",
                         str(THREADS)])[0]
    return {
        "n": N_SPEED, "m": M_SPEED,
        "sklearn_lloyd_ms_per_iter": sk_ms, "sklearn_threads": pools,
        "sklearn_lloyd_1thread_ms_per_iter": sk1_ms,
        "paper_ms_per_iter": ours["paper"]["ms_per_iter"],
        "exact_ms_per_iter": ours["exact"]["ms_per_iter"],
        "paper_ratio": ours["paper"]["ms_per_iter"] / sk_ms,
        "exact_ratio": ours["exact"]["ms_per_iter"] / sk_ms,
        "paper_ratio_1thread": ours["paper"]["ms_per_iter"] / sk1_ms,
        "exact_ratio_1thread": ours["exact"]["ms_per_iter"] / sk1_ms,
        "global_200x4_ms_median": glob["ms_median"],
        "global_200x4_ms_max": glob["ms_max"],
        "threads": THREADS,
        "paper_threads_ms_per_iter": par["paper"]["ms_per_iter"],
        "exact_threads_ms_per_iter": par["exact"]["ms_per_iter"],
        "paper_threads_ratio": par["paper"]["ms_per_iter"] / sk_ms,
        "exact_threads_ratio": par["exact"]["ms_per_iter"] / sk_ms,
        "global_threads_200x4_ms_median": glob_par["ms_median"],
        "same_H_any_threads": par["paper"]["H"] == ours["paper"]["H"]
                              and par["exact"]["H"] == ours["exact"]["H"]
                              and glob_par["H_mean"] == glob["H_mean"],
    }


def memory(build, plan, out):
    clients = os.path.join(out, "clients_10M.csv")
    robots = os.path.join(out, "robots_16.csv")
    result = os.path.join(out, "plan_10M.json")
    subprocess.run([os.path.join(build, "gen_clients"), str(N_MEM), "1", "10", clients],
                   check=True)
    rng = np.random.default_rng(2)
    with open(robots, "w") as f:
        f.write("id,x,y,theta,speed\n")
        for i in range(M_MEM):
            x, y = rng.uniform(0, 10, 2)
            f.write(f"{i + 1},{x:.4f},{y:.4f},0,{rng.uniform(0.5, 0.8):.4f}\n")
    t0 = time.perf_counter()
    proc = subprocess.Popen([plan, "--clients", clients, "--robots", robots, "--out", result])
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    if status != 0:
        raise RuntimeError(f"tsc-plan failed with status {status}")
    with open(result) as f:
        plan_json = json.load(f)
    csv_bytes = os.path.getsize(clients)
    rss = usage.ru_maxrss * 1024  # kilobytes on Linux
    for p in (clients, robots, result):
        os.remove(p)
    return {
        "n": N_MEM, "m": M_MEM, "csv_bytes": csv_bytes, "max_rss_bytes": rss,
        "rss_over_csv": rss / csv_bytes, "rss_over_xy_arrays": rss / (16 * N_MEM),
        "wall_s": wall, "user_s": usage.ru_utime, "method": plan_json["method"],
        "H": plan_json["H"], "H_start": plan_json["H_start"],
        "converged": plan_json["converged"],
    }


def certificates(build):
    out = []
    for n, trials, tol in CERT_SETS:
        rows = run_json([os.path.join(build, "opt_cert"), str(n), str(trials), str(CERT_BUDGET_S),
                         str(THREADS), str(tol)])
        summary = next(r for r in rows if r.get("summary"))
        summary["instances"] = [r for r in rows if not r.get("summary")]
        out.append(summary)
    return out


def quality(build):
    rows = run_json([os.path.join(build, "opt_quality"), "200", "1000"])
    return next(r for r in rows if r.get("summary"))


def goal(ok):
    return "met" if ok else "MISSED"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default="out/bench/opt")
    a = ap.parse_args()
    bench = os.path.join(a.build, "bench", "opt")
    os.makedirs(a.out, exist_ok=True)
    load = os.getloadavg()[0]
    print(f"load average {load:.2f} on {os.cpu_count()} cores"
          + (" (busy machine: timings and ratios are unreliable)" if load > 1.0 else ""))
    steps = progress(desc="bench-opt", total=3, unit="step")
    steps.set_postfix_str("speed vs scikit-learn")
    res = {"load_average": load, "speed": speed(bench, a.out)}
    steps.update()
    s = res["speed"]
    print(f"speed, {s['n']} clients x {s['m']} robots, ms per iteration "
          f"(sklearn threads {', '.join(s['sklearn_threads'])}):")
    print(f"  sklearn KMeans lloyd {s['sklearn_lloyd_ms_per_iter']:8.2f}"
          f"   (1 thread: {s['sklearn_lloyd_1thread_ms_per_iter']:.2f})")
    print(f"  paper (1 thread)    {s['paper_ms_per_iter']:8.2f}   ratio {s['paper_ratio']:.2f}x"
          f"  (goal <= 1.0x: {goal(s['paper_ratio'] <= 1.0)}; vs 1-thread sklearn "
          f"{s['paper_ratio_1thread']:.2f}x)")
    print(f"  exact (1 thread)    {s['exact_ms_per_iter']:8.2f}   ratio {s['exact_ratio']:.2f}x"
          f"  (goal <= 2.0x: {goal(s['exact_ratio'] <= 2.0)}; vs 1-thread sklearn "
          f"{s['exact_ratio_1thread']:.2f}x)")
    print(f"  paper ({THREADS} threads)   {s['paper_threads_ms_per_iter']:8.2f}   ratio "
          f"{s['paper_threads_ratio']:.2f}x  (goal <= 0.5x: {goal(s['paper_threads_ratio'] <= 0.5)})")
    print(f"  exact ({THREADS} threads)   {s['exact_threads_ms_per_iter']:8.2f}   ratio "
          f"{s['exact_threads_ratio']:.2f}x")
    print(f"  global, 200 clients x 4 robots: median {s['global_200x4_ms_median']:.1f} ms, "
          f"max {s['global_200x4_ms_max']:.1f} ms"
          f"  (goal < 50 ms: {goal(s['global_200x4_ms_median'] < 50.0)}); "
          f"{THREADS} threads: median {s['global_threads_200x4_ms_median']:.1f} ms")
    print(f"  the same H on 1 and {THREADS} threads: {s['same_H_any_threads']}")
    sys.stdout.flush()
    res["certificates"] = certificates(bench)
    for c in res["certificates"]:
        ratio = c["cert_s_median"] / c["global_s_median"]
        if c["n"] == 50 and c["tol"] >= 1e-4:
            ok, want = c["worst_gap"] <= 1e-4 and c["cert_s_max"] <= 0.5, \
                "every instance proven within 0.01 % in <= 0.5 s"
        elif c["n"] == 50:
            ok, want = c["proven"] == c["trials"], "every instance proven optimal"
        else:
            ok, want = c["worst_gap"] <= 0.01, f"gap <= 1 % within {CERT_BUDGET_S:g} s"
        print(f"certificate, {c['n']} clients x {c['m']} robots, {c['trials']} instances, "
              f"{c['threads']} threads, proven at gap {c['tol']:g}: {c['proven']} proven, worst gap "
              f"{100 * c['worst_gap']:.4g} %, {c['improved']} plans improved on global")
        print(f"  time median {c['cert_s_median']:.3f} s, max {c['cert_s_max']:.3f} s; global "
              f"median {c['global_s_median']:.3f} s (certificate {ratio:.0f}x global)"
              f"  (goal {want}: {goal(ok)}); prototype: {PROTOTYPE[c['n']]}")
    sys.stdout.flush()
    sys.stdout.flush()
    steps.set_postfix_str("tsc-plan memory, 10M clients")
    res["memory"] = memory(bench, os.path.join(a.build, "host", "tsc-plan"), a.out)
    steps.update()
    mem = res["memory"]
    print(f"memory, tsc-plan --method {mem['method']} on {mem['n']} clients x {mem['m']} "
          f"robots: max RSS {mem['max_rss_bytes'] / 2**20:.0f} MiB, CSV {mem['csv_bytes'] / 2**20:.0f} MiB")
    print(f"  RSS / CSV size {mem['rss_over_csv']:.2f}x, RSS / x,y arrays "
          f"{mem['rss_over_xy_arrays']:.2f}x  (goal about <= 2x: {goal(mem['rss_over_csv'] <= 2.0)})"
          f"; {mem['wall_s']:.1f} s wall, {mem['user_s']:.1f} s user; "
          f"H {mem['H_start']:.6g} -> {mem['H']:.6g}")
    sys.stdout.flush()
    steps.set_postfix_str("quality, 200 seeds")
    res["quality"] = quality(bench)
    steps.update()
    steps.close()
    q = res["quality"]
    ma = q["mean_arrival_s"]
    print(f"quality, paper setting (50 clients, 4 robots), {q['seeds']} seeds, mean arrival s:")
    for k in ("paper", "exact", "global", "kmeans", "best_of_restarts"):
        print(f"  {k:17s} {ma[k]:.4f}")
    below = 1.0 - q["global_over_paper_mean_ratio"]
    print(f"  global below paper by {100 * below:.1f}% on average (goal >= 10%: {goal(below >= 0.10)})")
    share = q["global_within_0.1pct_of_best"] / q["seeds"]
    print(f"  global within 0.1% of the best of {q['restarts']} restarts on "
          f"{q['global_within_0.1pct_of_best']}/{q['seeds']} seeds (goal >= 95%: {goal(share >= 0.95)})")
    with open(os.path.join(a.out, "results.json"), "w") as f:
        json.dump(res, f, indent=2)
    print(f"results: {os.path.join(a.out, 'results.json')}")


if __name__ == "__main__":
    main()
