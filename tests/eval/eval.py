#!/usr/bin/env python3
"""The evaluation: runs the C evaluation programs and tsc-sim, writes tables (Markdown + CSV)
and PNG plots into OUT, and with --results the README's Results section.

    eval.py --build build --out out/eval --results tests/eval/RESULTS.md     (make eval)
    eval.py --build build --out out/bench/eval --quick                      (make bench-eval)
    eval.py --build build --out out/eval-safety --only safety [--quick]     (the safety run alone)

Every number in the tables is computed here from the programs' CSV output of this run.
--quick runs the same pipeline on fewer trials (for make bench); it never writes RESULTS.md.
Exit 1 when the safety run misses one of its bars (safety.BARS), after writing everything
(not with --quick, whose few deployments are for timing and ratios, not for the bars).
"""
import argparse
import csv
import json
import os
import platform
import resource
import shlex
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tsc_tools.cli import progress  # noqa: E402

import safety  # noqa: E402  (tests/eval/safety.py, next to this file)

FULL = dict(fig5=200, lemma=200, reg=10000, deploy=50, safety=safety.FULL_RUNS)
QUICK = dict(fig5=40, lemma=50, reg=400, deploy=6, safety=safety.QUICK_RUNS)
SEED0 = 1                 # instance k of fig5, lemma1 and deploy uses seed SEED0 + k
REG_SEED = "0x7C5C2023"   # bench-reg's seed: the ideal Kobuki rows are its targets
REG_CONFIGS = [("kobuki", s) for s in ("0.15", "0.2", "0.3", "0.5")] + [("unicycle", s) for s in ("0.5", "0.8")]
METHODS = ["gradient", "kmeans", "paper", "exact", "global"]
SCENARIOS = [("fig4", "unicycle"), ("fig6", "kobuki")]
FACTS = {}               # figures quoted by the Results summary, filled as the tables are made
FIGURES = ["fig5_box.png", "reg.png", "deploy.png", "scenario_H.png", "clients_speed.png",
           "fig4-paper.png", "fig4-direct.png", "fig6-paper.png", "fig6-direct.png", "safety.png",
           "safety-k8.png"]


def machine():
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.machine()}, {os.cpu_count()} CPUs, {model}"


class Table:
    """A Markdown table with its provenance line, also written as CSV."""

    def __init__(self, name, title, header, note):
        self.name, self.title, self.header, self.note, self.rows = name, title, header, note, []

    def add(self, *cells):
        self.rows.append([c if isinstance(c, str) else f"{c}" for c in cells])

    def markdown(self):
        lines = [f"**{self.title}**", "", self.note, "",
                 "| " + " | ".join(self.header) + " |", "|" + "---|" * len(self.header)]
        lines += ["| " + " | ".join(r) + " |" for r in self.rows]
        return "\n".join(lines) + "\n"

    def write(self, out):
        (out / f"{self.name}.md").write_text(self.markdown())
        with open(out / f"{self.name}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.header)
            w.writerows(self.rows)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    cols = {}
    for k in rows[0].keys() if rows else []:
        vals = []
        for r in rows:
            try:
                vals.append(float(r[k]) if r[k] != "" else np.nan)
            except ValueError:
                vals.append(r[k])
        cols[k] = np.array(vals)
    return cols


def p95(x):
    """Nearest-rank 95th percentile (as bench-reg)."""
    x = np.sort(np.asarray(x))
    return x[int(np.ceil(0.95 * len(x))) - 1] if len(x) else np.nan


def f(v, digits=3):
    return "n/a" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.{digits}f}"


# ---- running -------------------------------------------------------------------------------

class Runner:
    def __init__(self, build, out, jobs):
        self.build, self.out, self.jobs = Path(build), Path(out), jobs
        self.raw = self.out / "raw"
        self.raw.mkdir(parents=True, exist_ok=True)
        self.commands = {}
        self.seconds = {}

    def cmd(self, name, argv):
        self.commands[name] = " ".join(shlex.quote(str(a)) for a in argv)
        return name, [str(a) for a in argv]

    def run_all(self, tasks):
        def one(task):
            name, argv = task
            t0 = time.monotonic()
            with open(self.raw / f"{name}.csv", "w") as fo:
                subprocess.run(argv, stdout=fo, check=True)
            self.seconds[name] = time.monotonic() - t0
            return name
        tasks = list(tasks)
        with ThreadPoolExecutor(max_workers=self.jobs) as ex, \
                progress(desc="eval: batteries", total=len(tasks), unit="run") as bar:
            for name in ex.map(one, tasks):
                bar.set_postfix_str(name)
                bar.update()


def tasks(r, n):
    b = r.build
    t = [r.cmd("fig5", [b / "eval/eval_opt", "fig5", n["fig5"], SEED0, 50, 10]),
         r.cmd("cert", [b / "eval/eval_opt", "cert", n["fig5"], SEED0, 50, 10])]
    for clients in (200, 50):
        t.append(r.cmd(f"lemma1-{clients}", [b / "eval/eval_opt", "lemma1", n["lemma"], SEED0, clients, 10]))
    for model in ("plant", "ideal"):
        for prof, speed in REG_CONFIGS:
            for law in ("paper", "ours"):
                t.append(r.cmd(f"reg-{model}-{prof}-{speed}-{law}",
                               [b / "eval/eval_reg", model, prof, speed, law, n["reg"], REG_SEED]))
    for setting in ("fig4", "fig6"):
        t.append(r.cmd(f"deploy-{setting}", [b / "eval/eval_deploy", setting, n["deploy"], SEED0]))
    return t


def scenarios(r):
    """tsc-sim on the demo's Fig. 4 and Fig. 6 scenarios, both modes; tsc-plot of each run."""
    runs = {}
    bar = progress(desc="eval: scenarios", total=2 * len(SCENARIOS), unit="run")
    for name, profile in SCENARIOS:
        for mode in ("paper", "direct"):
            bar.set_postfix_str(f"{name}-{mode}")
            d = r.out / "runs" / f"{name}-{mode}"
            d.mkdir(parents=True, exist_ok=True)
            argv = [r.build / "host/tsc-sim", "--clients", f"tests/demo/scenarios/{name}-clients.csv",
                    "--robots", f"tests/demo/scenarios/{name}-robots.csv", "--profile", profile,
                    "--mode", mode, "--scenario", name, "--out", d]
            key, argv = r.cmd(f"{name}-{mode}", argv)
            line = subprocess.run(argv, check=True, capture_output=True, text=True).stdout.strip()
            plot = [sys.executable, "-m", "tsc_tools.plot", str(d), "-o", str(r.out / f"{name}-{mode}.png")]
            subprocess.run(plot, check=True, capture_output=True, env=dict(os.environ, PYTHONPATH="tools"))
            runs[key] = dict(dir=d, line=line, summary=json.loads((d / "summary.json").read_text()),
                             H=read_csv(d / "H.csv"))
            bar.update()
    bar.close()
    return runs


# ---- RESULTS.md section 1: Fig. 5 --------------------------------------------------------------

def fig5(r, n, note):
    d = read_csv(r.raw / "fig5.csv")
    t = Table("fig5", f"Fig. 5 comparison: mean arrival time H / total weight (s; unit weights), {n['fig5']} instances",
              ["method", "mean", "std", "median", "min", "max", "best in", "vs paper (mean ratio)"], note)
    best = np.argmin(np.vstack([d[m] for m in METHODS]), axis=0)
    for i, m in enumerate(METHODS):
        x = d[m]
        t.add(m, f(x.mean()), f(x.std(ddof=1)), f(np.median(x)), f(x.min()), f(x.max()),
              f"{int(np.sum(best == i))}", f(np.mean(x / d["paper"])))
    FACTS["fig5"] = dict(mean={m: float(d[m].mean()) for m in METHODS}, n=len(d["paper"]),
                         global_best=int(np.sum(best == METHODS.index("global"))),
                         global_vs_paper=float(np.mean(d["global"] / d["paper"])))
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=100)
    ax.boxplot([d[m] for m in METHODS], showmeans=True, meanline=True,
               meanprops=dict(color="red", linewidth=1.5), medianprops=dict(color="gray"))
    ax.set_xticks(range(1, len(METHODS) + 1), ["gradient\n(ref. 28 style)", "k-means\n(ref. 30 style)",
                                               "paper\n(mean, eq. 6)", "exact\n(median)", "global"])
    ax.set_ylabel("mean arrival time H / total weight [s]")
    ax.set_title(f"Fig. 5 setting: 50 clients, 4 robots, {n['fig5']} instances (red: mean)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(r.out / "fig5_box.png")
    plt.close(fig)
    return t, dict(steps_median=float(np.median(d["gradient_steps"])), steps_max=float(d["gradient_steps"].max()))


# ---- the certified bound on the Fig. 5 instances -------------------------------------------

def cert(r, n, note):
    d = read_csv(r.raw / "cert.csv")
    lb = d["lower_bound_s"]
    k = len(lb)
    proven = d["proven"] == 1
    by_root = proven & (d["nodes"] == 0)
    improved = d["H_best_s"] < d["H_global_s"] * (1 - 1e-9)
    t = Table("cert", f"Certified optimality gap on the Fig. 5 instances: H / lower bound - 1, {k} instances",
              ["method", "mean (%)", "median (%)", "p95 (%)", "max (%)", "within 0.01 %", "within 1 %"], note)
    gaps = {}
    for m, col in (("global", "H_global_s"), ("exact", "H_exact_s"), ("paper", "H_paper_s")):
        g = np.maximum(d[col] / lb - 1.0, 0.0)
        gaps[m] = g
        t.add(m, f(100 * g.mean(), 4), f(100 * np.median(g), 4), f(100 * p95(g), 4), f(100 * g.max(), 4),
              f"{int(np.sum(g <= 1e-4))} / {k}", f"{int(np.sum(g <= 1e-2))} / {k}")
    FACTS["cert"] = dict(n=k, proven=int(proven.sum()), root=int(by_root.sum()), improved=int(improved.sum()),
                         t_median=float(np.median(d["cert_s"])), t_max=float(d["cert_s"].max()),
                         nodes_max=int(d["nodes"].max()),
                         mean={m: float(g.mean()) for m, g in gaps.items()},
                         worst_global=float(gaps["global"].max()))
    return t


# ---- RESULTS.md section 4: Lemma 1 -------------------------------------------------------------

def lemma1(r, n, note):
    t = Table("lemma1", f"Lemma 1: does the mean update (eq. 6) raise H? {n['lemma']} instances per setting",
              ["clients", "instances with a rise", "rising iterations", "largest rise (%)",
               "mean largest rise per rising instance (%)", "mean total rise per rising instance (%)",
               "final H above the best iterate (instances)", "largest final excess (%)",
               "mean iterations", "converged"], note)
    for clients in (200, 50):
        d = read_csv(r.raw / f"lemma1-{clients}.csv")
        rising = d["rises"] > 0
        excess = (d["H_final_s"] - d["H_min_s"]) / d["H_min_s"]
        FACTS.setdefault("lemma", {})[clients] = (int(rising.sum()), len(rising), 100 * float(d["max_rise_rel"].max()))
        t.add(f"{clients}", f"{int(rising.sum())} / {len(rising)}", f"{int(d['rises'].sum())}",
              f(100 * d["max_rise_rel"].max(), 4),
              f(100 * d["max_rise_rel"][rising].mean(), 4) if rising.any() else "n/a",
              f(100 * d["sum_rise_rel"][rising].mean(), 4) if rising.any() else "n/a",
              f"{int(np.sum(excess > 1e-12))}", f(100 * excess.max(), 4),
              f(d["iterations"].mean(), 1), f"{int(d['converged'].sum())} / {len(rising)}")
    return t


# ---- RESULTS.md section 3: regulator -----------------------------------------------------------

def reg(r, n, note_ideal, note_plant):
    ti = Table("reg_ideal", f"Regulator on the ideal saturated unicycle (reg_sim), {n['reg']} random targets per row",
               ["profile", "speed (m/s)", "r_min (m)", "law", "arrived (%)", "path/bound mean", "p95", "max"], note_ideal)
    tp = Table("reg_plant", f"Whole node on the plant (closed loop through the Kobuki byte stream), {n['reg']} random targets per row",
               ["profile", "speed (m/s)", "law", "arrived (%)", "path/bound mean", "p95", "max",
                "mean over targets both laws reach", "time to HOLD mean (s)", "miss at HOLD max (m)",
                "speed at HOLD max (m/s)", "at rest: miss max (m)", "at rest: beyond 0.05 m (%)"], note_plant)
    summary = {}
    for model, table in (("ideal", ti), ("plant", tp)):
        for prof, speed in REG_CONFIGS:
            both = {law: read_csv(r.raw / f"reg-{model}-{prof}-{speed}-{law}.csv") for law in ("paper", "ours")}
            common = (both["paper"]["arrived"] == 1) & (both["ours"]["arrived"] == 1)
            if model == "plant":
                common &= ~np.isnan(both["paper"]["ratio"]) & ~np.isnan(both["ours"]["ratio"])
            for law in ("paper", "ours"):
                d = both[law]
                ratio = d["ratio"][~np.isnan(d["ratio"])]
                arrived = 100.0 * np.mean(d["arrived"] == 1)
                summary[(model, prof, speed, law)] = (arrived, ratio.mean() if len(ratio) else np.nan, p95(ratio))
                lo = FACTS.setdefault("reg", {}).setdefault((model, law), [arrived, prof, speed])
                if arrived < lo[0]:
                    FACTS["reg"][(model, law)] = [arrived, prof, speed]
                name = "paper (eq. 16 as printed)" if law == "paper" else "ours (fixed-time + run-out)"
                if model == "ideal":
                    omax = np.pi if prof == "unicycle" else min(np.pi, 2 * (0.7 - float(speed)) / 0.23)
                    table.add(prof, speed, f(float(speed) / omax), name, f(arrived, 2), f(ratio.mean(), 4),
                              f(p95(ratio), 4), f(ratio.max(), 4))
                else:
                    ok = d["arrived"] == 1
                    table.add(prof, speed, name, f(arrived, 2), f(ratio.mean(), 4), f(p95(ratio), 4),
                              f(ratio.max(), 4), f(d["ratio"][common].mean(), 4),
                              f(np.nanmean(d["time_s"][ok]), 2), f(np.nanmax(d["miss_hold_m"][ok]), 4),
                              f(np.nanmax(d["v_hold_m_s"][ok]), 3), f(np.nanmax(d["miss_rest_m"][ok]), 4),
                              f(100.0 * np.mean(d["miss_rest_m"][ok] > 0.05), 2))
                    worst = FACTS.setdefault("rest", [0.0, "", ""])
                    if law == "ours" and np.nanmax(d["miss_rest_m"][ok]) > worst[0]:
                        FACTS["rest"] = [float(np.nanmax(d["miss_rest_m"][ok])), prof, speed,
                                         100.0 * float(np.mean(d["miss_rest_m"][ok] > 0.05)),
                                         float(np.nanmax(d["v_hold_m_s"][ok]))]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), dpi=100)
    for row, model in enumerate(("ideal", "plant")):
        for prof, marker in (("kobuki", "o"), ("unicycle", "s")):
            speeds = [s for p, s in REG_CONFIGS if p == prof]
            for law, color in (("paper", "tab:red"), ("ours", "tab:blue")):
                vals = [summary[(model, prof, s, law)] for s in speeds]
                x = [float(s) for s in speeds]
                lab = f"{prof}, {law}"
                axes[row, 0].plot(x, [v[0] for v in vals], marker=marker, color=color, label=lab,
                                  linestyle="-" if prof == "kobuki" else "--")
                axes[row, 1].plot(x, [v[1] for v in vals], marker=marker, color=color, label=f"{lab}: mean",
                                  linestyle="-" if prof == "kobuki" else "--")
                axes[row, 1].plot(x, [v[2] for v in vals], marker=marker, color=color, alpha=0.45,
                                  label=f"{lab}: p95", linestyle=":")
        what = "regulator, ideal unicycle" if model == "ideal" else "whole node on the plant"
        axes[row, 0].set_title(f"arrival rate ({what})")
        axes[row, 0].set_ylabel("targets reached [%]")
        axes[row, 1].set_title(f"path / relaxed-Dubins bound ({what})")
        axes[row, 1].set_ylabel("ratio")
        for ax in axes[row]:
            ax.set_xlabel("speed [m/s]")
            ax.grid(alpha=0.3)
        axes[row, 0].legend(fontsize=7)
        axes[row, 1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(r.out / "reg.png")
    plt.close(fig)
    return ti, tp


# ---- RESULTS.md section 5: deployment ----------------------------------------------------------

def deploy(r, n, note):
    t = Table("deploy", f"Deployment through the simulator: paper mode against direct mode, {n['deploy']} instances per setting",
              ["setting", "mode", "deployed", "deployed at, mean (s from the start)", "time to within 1% of final H mean (s)",
               "integral of H mean (s^2)", "final mean arrival time mean (s)",
               "paper/direct: time to 1% (mean ratio)", "paper/direct: integral (mean ratio)",
               "direct better: time to 1% / integral / final H"], note)
    data = {}
    for setting in ("fig4", "fig6"):
        d = read_csv(r.raw / f"deploy-{setting}.csv")
        modes = {m: {k: v[d["mode"] == m] for k, v in d.items()} for m in ("paper", "direct")}
        data[setting] = modes
        p, q = modes["paper"], modes["direct"]
        r_t1 = np.mean(p["t1_s"] / q["t1_s"])
        r_int = np.mean(p["int_H_s2"] / q["int_H_s2"])
        FACTS.setdefault("deploy", {})[setting] = dict(
            t1=(float(p["t1_s"].mean()), float(q["t1_s"].mean())), r_int=float(r_int),
            arrival=(float(p["mean_arrival_s"].mean()), float(q["mean_arrival_s"].mean())), n=len(p["seed"]))
        wins = (f"{int(np.sum(q['t1_s'] < p['t1_s']))} / {int(np.sum(q['int_H_s2'] < p['int_H_s2']))}"
                f" / {int(np.sum(q['H_final_s'] < p['H_final_s']))} of {len(p['seed'])}")
        for m in ("paper", "direct"):
            x = modes[m]
            t.add(setting, m, f"{int(x['ok'].sum())} / {len(x['ok'])}", f(np.nanmean(x["deployed_s"]), 2),
                  f(x["t1_s"].mean(), 2), f(x["int_H_s2"].mean(), 1), f(x["mean_arrival_s"].mean(), 4),
                  f(r_t1, 3) if m == "paper" else "", f(r_int, 4) if m == "paper" else "",
                  wins if m == "paper" else "")
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), dpi=100)
    for k, (key, label) in enumerate((("deployed_s", "deployed at [s from the start]"), ("t1_s", "time to within 1% of final H [s]"),
                                      ("mean_arrival_s", "final mean arrival time [s]"))):
        vals, labels = [], []
        for setting in ("fig4", "fig6"):
            for m in ("paper", "direct"):
                vals.append(data[setting][m][key])
                labels.append(f"{setting}\n{m}")
        axes[k].boxplot(vals, showmeans=True, meanline=True, meanprops=dict(color="red"))
        axes[k].set_xticks(range(1, len(labels) + 1), labels)
        axes[k].set_title(label)
        axes[k].grid(alpha=0.3)
    fig.suptitle(f"paper mode (one waypoint per mean iteration) vs direct mode (global optimum), {n['deploy']} instances")
    fig.tight_layout()
    fig.savefig(r.out / "deploy.png")
    plt.close(fig)
    runs = sum(len(data[s_][m]["seed"]) for s_ in data for m in data[s_])
    secs = sum(r.seconds[f"deploy-{s_}"] for s_ in data)
    t.note += f" The {runs} deployments took {secs:.1f} s wall in all (two programs, run alongside other jobs)."
    fw = np.concatenate([data[s_][m]["first_wp_s"] for s_ in data for m in data[s_]])
    return t, dict(first_wp_min=float(fw.min()), first_wp_max=float(fw.max()))


# ---- RESULTS.md section 2: scenarios -----------------------------------------------------------

def scenario_tables(r, runs, note):
    t = Table("scenarios", "Fig. 4 and Fig. 6 scenarios through the simulator",
              ["scenario", "mode", "deployed after first waypoint (s)", "plans", "final mean arrival (s)",
               "robot: speed (m/s) -> clients, final position (m)"], note)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=100)
    fig2, axes2 = plt.subplots(1, 2, figsize=(11, 4), dpi=100)
    for k, (name, _) in enumerate(SCENARIOS):
        for j, mode in enumerate(("paper", "direct")):
            run = runs[f"{name}-{mode}"]
            s = run["summary"]
            robots = sorted(s["robots"], key=lambda x: x["id"])
            desc = "; ".join(f"{x['id']}: {x['speed']:g} -> {x['clients']}, ({x['final'][0]:.2f}, {x['final'][1]:.2f})"
                             for x in robots)
            plans = sum(1 for e in s["events"] if e["type"] in ("plan", "iteration"))
            t.add(name, mode, f(s["deployment_time_s"], 2), f"{plans}", f(s["mean_arrival_s"], 4), desc)
            H = run["H"]
            axes[k].plot(H["t"], H["H_true_s"] / len(s["clients"]), label=f"{mode} mode")
            speeds = [x["speed"] for x in robots]
            counts = [x["clients"] for x in robots]
            order = [c for _, c in sorted(zip(speeds, counts))]
            FACTS.setdefault("monotone", {})[f"{name} {mode}"] = all(a < b for a, b in zip(order, order[1:]))
            width = 0.35
            axes2[k].bar(np.arange(len(speeds)) + (j - 0.5) * width, counts, width, label=f"{mode} mode")
            axes2[k].set_xticks(np.arange(len(speeds)), [f"robot {x['id']}\n{x['speed']:g} m/s" for x in robots])
        axes[k].set_title(f"{name}: true H over time (mean arrival time)")
        axes[k].set_xlabel("t [s]")
        axes[k].set_ylabel("H / total weight [s]")
        axes[k].grid(alpha=0.3)
        axes[k].legend()
        axes2[k].set_title(f"{name}: clients per robot against speed")
        axes2[k].set_ylabel("clients served")
        axes2[k].grid(alpha=0.3, axis="y")
        axes2[k].legend()
    for fg, name in ((fig, "scenario_H.png"), (fig2, "clients_speed.png")):
        fg.tight_layout()
        fg.savefig(r.out / name)
        plt.close(fg)
    return t


# ---- RESULTS.md section 6: safety --------------------------------------------------------------

SAFETY_SETTINGS = safety.SETTINGS + [safety.CHECK]


def safety_tables(r, n, note, draw_worst):
    """The safety run (tests/eval/safety.py): tables, a summary plot and (draw_worst) the
    tightest deployment of each setting run again and drawn by tsc-plot. Returns (table,
    interventions table, failures)."""
    with progress(desc="eval: safety", total=len(SAFETY_SETTINGS) * n["safety"], unit="instance") as bar:
        t0 = time.monotonic()
        rows = safety.run_all(r.build, SAFETY_SETTINGS, n["safety"], r.out / "safety-scratch", r.jobs, bar)
        r.seconds["safety"] = time.monotonic() - t0
    shutil.rmtree(r.out / "safety-scratch", ignore_errors=True)
    safety.write_raw(rows, r.raw / "safety.csv")
    stats = [safety.stats(s, rows) for s in SAFETY_SETTINGS]
    t = Table("safety", f"Safety: avoidance on (default) against --separation-m 0, {n['safety']} deployments per setting",
              ["setting", "seeds", "deployments with a contact: on / off", "contacts: on / off",
               "closest - contact, least (m): on / off", "closest - contact, mean on (m)", "deployed (%): on / off",
               "mean deployment time (s): on / off", "time on/off (ratio of means)", "time on/off, largest",
               "final H / tsc-plan global: max / mean", "bars"], note)
    ti = Table("safety_interventions", "Safety: interventions per deployment (mean over the deployments, avoidance on)",
               ["setting"] + [label for _, label in safety.INTERVENTIONS], note)
    failures = []
    for st in stats:
        s_ = st.setting
        bad = st.failures()
        failures += [f"{s_.name}: {b}" for b in bad]
        t.add(f"{s_.name}: {s_.title}", f"{s_.seed0}..{s_.seed0 + st.n - 1}",
              f"{st.contact_runs[0]} / {st.contact_runs[1]} of {st.n}", f"{st.contacts[0]} / {st.contacts[1]}",
              f"{st.clearance_min_m[0]:+.3f} / {st.clearance_min_m[1]:+.3f}", f"{st.clearance_mean_m:+.3f}",
              f"{100 * st.deployed[0]:.0f} / {100 * st.deployed[1]:.0f}",
              f"{st.time_mean_s[0]:.1f} / {st.time_mean_s[1]:.1f}", f(st.time_ratio), f(st.time_ratio_max),
              f"{st.H_ratio_max:.4f} / {st.H_ratio_mean:.4f}", "pass" if not bad else "FAIL: " + "; ".join(bad))
        ti.add(s_.name, *[f(st.per_deployment[k], 2) for k, _ in safety.INTERVENTIONS])
        if not draw_worst:
            continue
        d = safety.rerun_worst(r.build, st, r.out / "safety-runs" / s_.name)
        plot = [sys.executable, "-m", "tsc_tools.plot", str(d), "-o", str(r.out / f"safety-{s_.name}.png"),
                "--title", f"{s_.name} seed {st.worst_seed}: the least clearance of the setting, avoidance on"]
        subprocess.run(plot, check=True, capture_output=True, env=dict(os.environ, PYTHONPATH="tools"))
    FACTS["safety"] = stats
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), dpi=100)
    names = [st.setting.name for st in stats]
    for k, (tag, label) in enumerate((("on", "avoidance on"), ("off", "--separation-m 0"))):
        clear = [[float(x[f"closest_m_{tag}"]) - float(x[f"contact_m_{tag}"]) for x in rows if x["setting"] == nm]
                 for nm in names]
        pos = np.arange(len(names)) * 2.5 + k * 0.9
        b = axes[0].boxplot(clear, positions=pos, widths=0.8, patch_artist=True)
        for box in b["boxes"]:
            box.set_facecolor("tab:blue" if tag == "on" else "tab:red")
            box.set_alpha(0.5)
        axes[0].plot([], [], color="tab:blue" if tag == "on" else "tab:red", lw=6, alpha=0.5, label=label)
    axes[0].axhline(0.0, color="black", lw=1, label="contact")
    axes[0].axhline(safety.CLEARANCE_MIN_M, color="tab:green", ls="--", lw=1, label=f"bar +{safety.CLEARANCE_MIN_M} m")
    axes[0].set_xticks(np.arange(len(names)) * 2.5 + 0.45, names)
    axes[0].set_ylabel("closest approach - contact distance [m]")
    axes[0].set_title("closest approach per deployment")
    axes[0].legend(fontsize="small")
    ratios = [[float(x["time_s_on"]) / float(x["time_s_off"]) for x in rows if x["setting"] == nm] for nm in names]
    axes[1].boxplot(ratios, showmeans=True, meanline=True, meanprops=dict(color="red"))
    axes[1].axhline(safety.TIME_RATIO_MAX, color="tab:green", ls="--", lw=1, label=f"bar {safety.TIME_RATIO_MAX}x (on the means)")
    axes[1].set_xticks(range(1, len(names) + 1), names)
    axes[1].set_ylabel("deployment time: on / --separation-m 0")
    axes[1].set_title("time cost of avoidance per deployment (red: mean)")
    axes[1].legend(fontsize="small")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(r.out / "safety.png")
    plt.close(fig)
    t.note += (f" The {2 * len(rows)} simulations and {len(rows)} plans took {r.seconds['safety']:.0f} s wall "
               f"({r.jobs} at a time).")
    return t, ti, failures


def safety_note(r, target, mach, n):
    sim = r.cmd("safety-sim", ["build/host/tsc-sim", "--clients", "CLIENTS.csv", "--robots", "ROBOTS.csv", "--profile",
                               "PROFILE", "--out", "DIR", "--quiet"])[0]
    plan = r.cmd("safety-plan", ["build/host/tsc-plan", "--clients", "CLIENTS.csv", "--robots", "ROBOTS.csv",
                                 "--method", "global"])[0]
    seeds = "; ".join(f"{s.name}: {s.seed0}..{s.seed0 + n['safety'] - 1}" for s in SAFETY_SETTINGS)
    return (f"Made by `{target}` (per instance `{r.commands[sim]}`, the same with `--separation-m 0`, and "
            f"`{r.commands[plan]}`; instances drawn by "
            f"tests/eval/safety.py). Seeds: {seeds}. Machine: {mach}.")


def report_safety(failures, enforced):
    """Print the bars and what missed them; the exit status: 1 when a bar is missed and the
    bars are enforced (the full run; the quick run has too few deployments to judge them)."""
    verdict = "every setting passes" if not failures else ("FAILED" if enforced else "missed (not enforced on --quick)")
    print(f"safety bars ({safety.BARS}): {verdict}")
    for line in failures:
        print(f"  {'FAIL' if enforced else 'miss'} {line}")
    return 1 if failures and enforced else 0


# ---- the report ----------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--build", default="build")
    ap.add_argument("--out", default="out/eval")
    ap.add_argument("--quick", action="store_true", help="fewer trials (make bench-eval)")
    ap.add_argument("--results", help="write the README's Results section here (full runs only)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--only", choices=["safety"], help="run only this part (no RESULTS.md)")
    ns = ap.parse_args(argv)
    if (ns.quick or ns.only) and ns.results:
        ap.error("--results needs the full run")
    n = QUICK if ns.quick else FULL
    r = Runner(ns.build, ns.out, ns.jobs)
    target = "make bench-eval" if ns.quick else "make eval"
    mach = machine()
    if ns.only == "safety":
        t0 = time.monotonic()
        tables = safety_tables(r, n, safety_note(r, "eval.py --only safety" + (" --quick" if ns.quick else ""), mach, n),
                               not ns.quick)
        print(f"eval.py --only safety: {time.monotonic() - t0:.1f} s wall on {mach}; outputs in {r.out}")
        for t in tables[:2]:
            t.write(r.out)
            print()
            print(t.markdown())
        return report_safety(tables[2], not ns.quick)
    t0 = time.monotonic()
    r.run_all(tasks(r, n))
    runs = scenarios(r)
    tsafe, tinter, failures = safety_tables(r, n, safety_note(r, target, mach, n), not ns.quick)
    wall = time.monotonic() - t0
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = ru.ru_utime + ru.ru_stime

    def note(*names, seeds):
        cmds = "; ".join(f"`{r.commands[x]}`" for x in names)
        return f"Made by `{target}` ({cmds}). Seeds: {seeds}. Machine: {mach}."

    inst = f"instance k uses seed {SEED0} + k, k = 0..N-1"
    t5, grad = fig5(r, n, note("fig5", seeds=f"{inst} (N = {n['fig5']}); global is seeded with the instance's seed"))
    tc = cert(r, n, note("cert", seeds=f"{inst} (N = {n['fig5']}); global is seeded with the instance's seed"))
    tl = lemma1(r, n, note("lemma1-200", "lemma1-50", seeds=f"{inst} (N = {n['lemma']})"))
    ideal_names = [f"reg-ideal-{p}-{s}-{law}" for p, s in REG_CONFIGS[:1] for law in ("paper", "ours")]
    plant_names = [f"reg-plant-{p}-{s}-{law}" for p, s in REG_CONFIGS[:1] for law in ("paper", "ours")]
    more = " and the same for every profile, speed and law in the table"
    ti, tp = reg(r, n, note(*ideal_names, seeds=f"targets from {REG_SEED} (bench-reg's){more}"),
                 note(*plant_names, seeds=f"targets from {REG_SEED}{more}"))
    td, dinfo = deploy(r, n, note("deploy-fig4", "deploy-fig6", seeds=f"{inst} (N = {n['deploy']})"))
    ts = scenario_tables(r, runs, note(*[f"{a}-{m}" for a, _ in SCENARIOS for m in ("paper", "direct")],
                                       seeds="the demo's scenario files (tests/demo/gen_scenarios.py: seeds 4 and 6)"))
    tables = [t5, tl, ti, tp, td, ts, tc, tsafe, tinter]
    for t in tables:
        t.write(r.out)
    (r.out / "gradient.json").write_text(json.dumps(grad))
    print(f"{target}: {wall:.1f} s wall, {cpu:.1f} s CPU in the programs, on {mach}; outputs in {r.out}")
    for t in tables:
        print()
        print(t.markdown())
    if ns.results:
        write_results(Path(ns.results), r, tables, dict(grad, **dinfo, cpu=cpu), wall, mach)
    return report_safety(failures, not ns.quick)


def summary():
    """Bullets stating what the tables show, every figure taken from this run's FACTS."""
    F, out = FACTS, []
    m, n5 = F["fig5"]["mean"], F["fig5"]["n"]
    if m["paper"] < min(m["gradient"], m["kmeans"]):
        out.append(f"- Fig. 5 reproduced: over {n5} instances the paper's method has a lower mean arrival time "
                   f"({m['paper']:.3f} s) than the gradient ({m['gradient']:.3f} s) and k-means ({m['kmeans']:.3f} s) "
                   f"baselines, as the paper reports.")
    else:
        out.append(f"- Fig. 5 not reproduced: over {n5} instances the paper's method ({m['paper']:.3f} s) is not "
                   f"below both baselines (gradient {m['gradient']:.3f} s, k-means {m['kmeans']:.3f} s).")
    out.append(f"- Beaten: `global` brings the mean arrival time to {m['global']:.3f} s, on average "
               f"{100 * (1 - F['fig5']['global_vs_paper']):.1f}% below the paper's method, and is the lowest of the "
               f"five methods in {F['fig5']['global_best']} of {n5} instances; `exact` alone gives {m['exact']:.3f} s.")
    C = F["cert"]
    out.append(f"- Certified: the lower bound proves the best plan optimal (within 1e-6) on {C['proven']} of "
               f"{C['n']} instances: `global`'s, or on {C['improved']} a better one the certificate found "
               f"(`global` up to {100 * C['worst_global']:.2g}% above it there); against that bound the paper's "
               f"method is {100 * C['mean']['paper']:.1f}% above the optimum on average and `exact` "
               f"{100 * C['mean']['exact']:.1f}%.")
    parts = [f"{a} of {b} instances with {c} clients (by up to {mx:.2f}%)" for c, (a, b, mx) in sorted(F["lemma"].items(), reverse=True)]
    if any(a > 0 for a, _, _ in F["lemma"].values()):
        out.append("- Lemma 1 does not hold: the mean update raised H at some iteration in " + " and ".join(parts) + ".")
    else:
        out.append("- Lemma 1 held on every instance: the mean update never raised H.")
    for model, what in (("ideal", "the ideal saturated unicycle"), ("plant", "the plant (whole node)")):
        po, ou = F["reg"][(model, "paper")], F["reg"][(model, "ours")]
        ours = ("reaches every target in every row" if ou[0] == 100.0 else
                f"reaches as few as {ou[0]:.2f}% ({ou[1]}, {ou[2]} m/s)")
        out.append(f"- Regulator on {what}: the paper's law as printed reaches as few as {po[0]:.2f}% of the targets "
                   f"({po[1]}, {po[2]} m/s); ours {ours}.")
    rest = F["rest"]
    if rest[0] > 0.05:
        out.append(f"- Limitation found: on the Kobuki plant the node declares HOLD within the arrival radius, but "
                   f"the base may still be moving then (up to {rest[4]:.2f} m/s) and coasts on at its 0.3 m/s^2: at "
                   f"{rest[2]} m/s up to {rest[0]:.2f} m, {rest[3]:.2f}% of the targets ending more than 0.05 m away "
                   f"at rest.")
    for setting, d in F["deploy"].items():
        out.append(f"- Deployment ({setting}, {d['n']} instances): H is within 1% of its final value after "
                   f"{d['t1'][1]:.1f} s in direct mode against {d['t1'][0]:.1f} s in paper mode; final mean arrival "
                   f"time {d['arrival'][1]:.3f} s against {d['arrival'][0]:.3f} s; integral of H paper/direct "
                   f"{d['r_int']:.3f}.")
    mono = [k for k, v in F["monotone"].items() if v]
    if mono:
        out.append("- Faster robots serve more clients (strictly increasing with speed) in: " + ", ".join(mono) + ".")
    sts = F["safety"]
    bad = [st.setting.name for st in sts if st.failures()]
    n_all = sum(st.n for st in sts)
    off = sum(st.contact_runs[1] for st in sts)
    out.append(f"- Safety ({n_all} deployments in {len(sts)} settings, each also run with --separation-m 0): "
               f"{sum(st.contact_runs[0] for st in sts)} with a contact against {off} without avoidance; "
               f"the least gap between two footprints {min(st.clearance_min_m[0] for st in sts):+.3f} m; "
               f"mean deployment time {min(st.time_ratio for st in sts):.3f}-{max(st.time_ratio for st in sts):.3f}x "
               f"the runs without avoidance; final H at most {max(st.H_ratio_max for st in sts):.4f}x tsc-plan's. "
               + ("Every bar holds in every setting." if not bad else "Bars missed in: " + ", ".join(bad) + "."))
    return "\n".join(out)


def write_results(path, r, tables, info, wall, mach):
    """The README's Results section: every table of this run, the figures copied next to it."""
    figdir = path.parent / "figures"
    figdir.mkdir(exist_ok=True)
    for name in FIGURES:
        shutil.copyfile(r.out / name, figdir / name)
    t5, tl, ti, tp, td, ts, tc, tsafe, tinter = tables
    C = FACTS["cert"]
    lo, hi = info["first_wp_min"], info["first_wp_max"]
    first_wp = f"{lo:.2f} s" if f"{lo:.2f}" == f"{hi:.2f}" else f"{lo:.2f}-{hi:.2f} s"
    rel = "figures"
    text = f"""## Results

Generated by `make eval` ({wall:.0f} s wall, {info['cpu']:.0f} s CPU, on {mach}); every number
below comes from that run (tables also in `out/eval/*.md` and `*.csv`, raw per-instance data in `out/eval/raw/`).
`make bench-eval` runs the same pipeline on fewer trials.

{summary()}

### 1. The paper's Fig. 5 comparison

50 clients uniform in 10 m x 10 m, the paper's 4 robots (starts (1,2), (0.5,1.5), (1.5,0.5),
(0.5,0.5), speeds 0.5-0.8 m/s), every method from the start positions. *gradient*: gradient
descent on H over the multiplicatively weighted partition (the paper's ref. 28 applied to the
discrete clients; Euler steps along -dH/dp scaled so the fastest-moving robot moves s, s from
0.05 m halved on every step failing Armijo's rule, down to 1e-6 m; median
{info['steps_median']:.0f} accepted steps). *kmeans*: Lloyd on plain distances ignoring the
speeds (ref. 30), then scored by H with the speeds. *paper*: the mean iteration of eq. 6.
*exact*: the same with the geometric median. *global*: multi-start search (host/opt).
"best in" counts the instances where a method is lowest (ties to the first listed).

{t5.markdown()}
![Fig. 5 box plot]({rel}/fig5_box.png)

#### How far from the optimum: the certified lower bound

On the same instances, `tsc_opt_cert` (host/README.md, "Certificate") proves a lower bound on
H from `global`'s plan: column generation on the set-covering relaxation, branch and price
where the relaxation has a gap. Run without a clock, so the table is the same on every
machine: {C['proven']} of {C['n']} instances proven optimal ({C['root']} by the root relaxation,
the rest by branch and price, at most {C['nodes_max']} nodes), {C['improved']} where the
certificate found a plan better than `global`'s; certificate time median {C['t_median']:.3f} s,
max {C['t_max']:.3f} s (one thread). The gap of each method's plan is against that bound, so it
is an upper bound on its true distance from the optimum (exact when the bound is proven).

{tc.markdown()}
### 2. The Fig. 4 and Fig. 6 scenarios

`tsc-sim` on the demo's scenario files: Fig. 4 (200 clients in 10 m x 10 m, 4 robots at the
paper's starts and speeds, ideal unicycle bases turning at most pi rad/s, since the firmware
refuses r_min = v/omega_max > 0.5 m) and Fig. 6 (2 Kobukis, 50 clients in 3 m x 3 m, starts
(0.15, 0.75) and (0.36, 0.05), 0.15 and 0.2 m/s). The whole product runs: dispatcher core,
each robot's node, robot loop and Kobuki driver, the plant, an in-memory bus. Paper mode sends
one waypoint per mean iteration (Steps 0-3); direct mode sends the global optimum once.

{ts.markdown()}
![Fig. 4, paper mode]({rel}/fig4-paper.png)
![Fig. 4, direct mode]({rel}/fig4-direct.png)
![Fig. 6, paper mode]({rel}/fig6-paper.png)
![Fig. 6, direct mode]({rel}/fig6-direct.png)
![H over time]({rel}/scenario_H.png)
![Clients per robot against speed]({rel}/clients_speed.png)

### 3. The regulator against the relaxed-Dubins bound

Random targets: distance uniform in [0.05, 5] m, bearing and heading uniform. *paper*: eq. 16
exactly as printed (unsigned power, plain saturation); *ours*: the fixed-time law with the
reachability guard and the relaxed-Dubins run-out (firmware/core/tsc_reg.h). Kobuki turn limit
min(pi, 2 (0.7 - v)/0.23) rad/s, unicycle pi rad/s; 100 Hz loop; p 0.75, q 2, k 2, eta 0.5.
Ideal unicycle: arrived = within 0.02 m on a loop tick; path/bound over the runs that pass
within 1 mm (a target just inside the turning circle can be passed within 1 mm on a path
shorter than the exact-hit bound). Plant: the whole robot from rest, one final waypoint over
CAN, the robot loop driving the Kobuki as kobuki_core does (base commands at most 50 Hz,
acceleration limiter 0.5 m/s^2 and 3.5 rad/s^2 speeding up, 0.6 and 4.2 braking;
firmware/robot/tsc_robot.h); arrived = the node reports HOLD; path/bound = (true path to HOLD
+ the distance left then) / bound. The bound assumes the cruise speed all along, but the Kobuki base accelerates
from rest at 0.3 m/s^2 and turns tighter than r_min while slow, so on the plant a ratio can be
well below 1 (short targets at the higher speeds). "at rest": where the base comes to a standstill
after HOLD (it coasts when HOLD comes while it still moves).

{ti.markdown()}
{tp.markdown()}
![Regulator]({rel}/reg.png)

### 4. Lemma 1

The paper's mean iteration from its start positions (200 and 50 uniform clients in 10 m x 10 m,
4 robots, 0.5-0.8 m/s), up to 1000 updates; a rise is H_(k+1) > H_k (1 + 1e-12). Rises are
relative to the H before the update.

{tl.markdown()}
### 5. Deployment: paper mode against direct mode

Through the simulator, as in 2, on seeded instances of both settings (fig4: 200 clients,
4 unicycle robots; fig6: 50 clients, 2 Kobukis; every robot heading pi/4). Times from the
dispatcher's start (robots at rest; discovery and configuration end with the first waypoint,
sent at {first_wp});
"time to within 1%" runs from the first waypoint until the true H stays within 1% of its final
value; the integral of the true H runs from 0 to the later of the two modes' deployments, H
held at its final value after a deployment.

{td.markdown()}
![Deployment]({rel}/deploy.png)

### 6. Safety: footprints, peer avoidance and conflict-aware dispatch

Every deployment through the simulator twice: with avoidance on (the default: every robot's
safety filter keeps r_i + r_j + 0.05 m between centres, and the dispatcher resolves predicted
conflicts before it sends) and with `--separation-m 0` (the paper's behaviour), from the same
instance; and `tsc-plan --method global` from the same starts. Settings: fig4 (200 clients in
10 m x 10 m, the paper's 4 unicycles at its starts, 0.5-0.8 m/s), fig4-random (the same from
random starts), fig6 (the paper's 2 Kobukis at its starts, 50 clients in 3 m x 3 m), k8
(8 Kobukis at random starts and headings in 5 m x 5 m, 120 clients, speeds uniform in
0.1-0.3 m/s), and k8-unseen (k8 on seeds {safety.UNSEEN_SEED0} on, never used while the filter and the
dispatcher were tuned: a check that the method is general). Random starts are at least
{safety.START_GAP_M} m apart and {safety.START_WALL_M} m inside the square; every robot has a Kobuki's
0.177 m footprint, so contact is 0.354 m. Closest approach: the smallest centre distance of
any two robots in the simulator's ground truth, checked after every robot tick; a contact is
two footprints starting to overlap (both bumpers trip). Deployment time: from the first
waypoint to the fleet holding its converged plan. Bars, avoidance on: {safety.BARS}.
The tightest deployment of each setting is drawn below (footprints, and the closest approach marked).

{tsafe.markdown()}
{tinter.markdown()}
![Safety]({rel}/safety.png)
![The tightest k8 deployment]({rel}/safety-k8.png)
"""
    path.write_text(text)


if __name__ == "__main__":
    sys.exit(main())
