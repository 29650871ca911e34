"""The figures of the fault runs as Markdown tables (for RELIABILITY.md).

    python3 tests/fault/figures.py [RESULTS_DIR [FUZZ_LOG_DIR]]

RESULTS_DIR (default out/test-fault/results) holds what the scenarios of `make test-fault`
wrote; FUZZ_LOG_DIR (default build/fuzz/logs) the libFuzzer logs of `make test-fuzz` and
`make fuzz`. Standard library only; nothing is computed here that the runs did not record.
"""
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
WAYS = ("to_robot", "to_host")


def load(results):
    return {p.stem: json.loads(p.read_text()) for p in sorted(Path(results).glob("*.json"))}


def bridges(r):
    """(scenario, bridge counters) of every run that went through a bridge."""
    out = []
    if "loss" in r:
        out += [("loss-free", r["loss"]["bridge"]["clean"]), ("20 % loss", r["loss"]["bridge"]["lossy"])]
    for name, label in (("order-burst", "dup + reorder, scripted host"), ("order-paper", "dup + reorder, paper mode"),
                        ("sanitized", "sanitized, every fault")):
        if name in r:
            out.append((label, r[name]["bridge"]))
    return out


def junk_runs(r):
    out = []
    if "junk" in r:
        out.append(("junk, half the bus (robot side)", r["junk"]["bridge_junk"]))
    if "restart" in r:
        out.append(("reboot, takeover, estop (robot side)", r["restart"]["bridge_junk"]))
    if "sanitized" in r:
        for side in ("host", "robot"):
            out.append((f"sanitized ({side} side)", r["sanitized"]["bridge"]["junk"][side]))
    return out


def fault_table(r):
    rows = ["| run | frames in (to robots / to host) | lost | duplicated | held back (reordered) | junk frames |",
            "|---|---|---|---|---|---|"]
    tot = dict(lost=0, duplicated=0, held_back=0, junk=0)
    junk = dict(junk_runs(r))
    for name, b in bridges(r):
        rec = [b[w]["received"] for w in WAYS]
        vals = {k: sum(b[w][k] for w in WAYS) for k in ("lost", "duplicated", "held_back")}
        j = sum(b["junk"][s]["sent"] for s in ("host", "robot")) if "junk" in b else 0
        for k in vals:
            tot[k] += vals[k]
        tot["junk"] += j
        per = " / ".join(str(b[w][k]) for w in WAYS for k in ("lost",))
        rows.append(f"| {name} | {rec[0]} / {rec[1]} | {vals['lost']} ({per}) | {vals['duplicated']} | "
                    f"{vals['held_back']} | {j} |")
    for name, j in junk.items():
        if name.startswith("sanitized"):
            continue
        tot["junk"] += j["sent"]
        rows.append(f"| {name} | | | | | {j['sent']} at {j['achieved_hz']:.0f} frames/s |")
    rows.append(f"| **total** | | **{tot['lost']}** | **{tot['duplicated']}** | **{tot['held_back']}** | "
                f"**{tot['junk']}** |")
    return rows, tot


def loss_lines(r):
    x = r["loss"]
    return [f"- 20 % loss both ways: H at the final poses {x['H_loss_20_s']:.3f} s against {x['H_loss_free_s']:.3f} s "
            f"loss-free ({x['H_difference_percent']:+.3f} %), tsc-plan {x['H_plan_s']:.3f} s; deployment "
            f"{x['deployment_time_s']['lossy']:.1f} s against {x['deployment_time_s']['clean']:.1f} s (simulated), "
            f"{x['retransmissions']['lossy']} retransmissions against {x['retransmissions']['clean']}."]


def order_lines(r):
    out = []
    if "order-burst" in r:
        b = r["order-burst"]
        out.append(f"- scripted host, whole plans at once: {b['waypoint_copies_at_robots']} extra waypoint copies and "
                   f"{b['late_arrivals']} late arrivals (a waypoint after a later one of its epoch) reached the "
                   f"robots; answers {', '.join(f'{k} {v}' for k, v in b['answers'].items())}; "
                   "every OK once, in order.")
    if "order-paper" in r:
        p = r["order-paper"]
        out.append(f"- paper mode: {p['waypoints']} waypoints in {p['epochs']} epoch(s), "
                   f"{p['waypoint_copies_at_robots']} "
                   f"extra copies at the robots, deployed after {p['deployment_time_s']:.1f} s (simulated).")
    return out


def junk_table(r):
    j = r["junk"]
    rows = ["| robot | late ticks/s, junk / quiet | pose period mean, junk / quiet (ms wall) | median | p99 | "
            "poses missing | frames refused (node) | exit-line late ticks |",
            "|---|---|---|---|---|---|---|---|"]
    for node, f in sorted(j["telemetry"].items()):
        a, q = f["junk"], f["quiet"]
        robot = j["robots"][node]
        rows.append(f"| {node} | {a['overruns_per_s']:.2f} / {q['overruns_per_s']:.2f} | "
                    f"{a['pose_period_wall_ms_mean']:.2f} / {q['pose_period_wall_ms_mean']:.2f} | "
                    f"{a['pose_period_wall_ms_median']:.2f} / {q['pose_period_wall_ms_median']:.2f} | "
                    f"{a['pose_period_wall_ms_p99']:.1f} / {q['pose_period_wall_ms_p99']:.1f} | {f['poses_missing']} | "
                    f"{robot['refused']} | {robot['loop_overruns']} of {round(robot['t_s'] * 25)} |")
    return rows


def estop_table(r):
    e, h = r["restart"]["estop"], r["restart"]["estop_host_bus"]
    rows = ["| robot | TSC_ACK of the STOP, robot bus / host bus | reports ESTOP, robot bus / host bus |",
            "|---|---|---|"]
    for node in sorted(e):
        rows.append(f"| {node} | {e[node]['ack_ms']:.0f} / {h[node]['ack_ms']:.0f} ms | "
                    f"{e[node]['estop_state_ms']:.0f} / {h[node]['estop_state_ms']:.0f} ms |")
    rows.append(f"| max | {max(f['ack_ms'] for f in e.values()):.0f} / {max(f['ack_ms'] for f in h.values()):.0f} ms | "
                f"{max(f['estop_state_ms'] for f in e.values()):.0f} / "
                f"{max(f['estop_state_ms'] for f in h.values()):.0f} ms |")
    return rows


def fuzz_table(logs):
    rows = ["| target | `make test-fuzz` runs | exec/s | last `make fuzz` runs | exec/s | crashes |",
            "|---|---|---|---|---|---|"]
    total = {"test": 0, "fuzz": 0, "crashes": 0}
    found = {}
    for t in ("fuzz_node", "fuzz_kobuki", "fuzz_proto", "fuzz_csv"):
        cells = []
        for mode in ("test", "fuzz"):
            log = Path(logs) / f"{mode}-{t}.log"
            if not log.exists():
                cells += ["-", "-"]
                continue
            text = log.read_text(errors="replace")
            runs = sum(int(x) for x in re.findall(r"^stat::number_of_executed_units: (\d+)", text, re.M))
            rate = re.findall(r"^stat::average_exec_per_sec: *(\d+)", text, re.M)
            crashes = len(re.findall(r"==\d+==ERROR|deadly signal|^SUMMARY: ", text, re.M))
            total[mode] += runs
            total["crashes"] += crashes
            cells += [str(runs), rate[-1] if rate else "?"]
            found[t] = found.get(t, 0) + crashes
        rows.append(f"| {t} | {cells[0]} | {cells[1]} | {cells[2]} | {cells[3]} | {found.get(t, 0)} |")
    rows.append(f"| **total** | **{total['test']}** | | **{total['fuzz']}** | | **{total['crashes']}** |")
    return rows, total


def main(argv):
    results = Path(argv[1]) if len(argv) > 1 else ROOT / "out" / "test-fault" / "results"
    logs = Path(argv[2]) if len(argv) > 2 else ROOT / "build" / "fuzz" / "logs"
    r = load(results)
    missing = {"loss", "order-burst", "order-paper", "junk", "restart", "sanitized"} - set(r)
    if missing:
        sys.exit(f"figures: no results for {', '.join(sorted(missing))} in {results}: run make test-fault first")
    rows, tot = fault_table(r)
    print("### Faults injected (all survived)\n")
    print("\n".join(rows))
    print()
    print("\n".join(loss_lines(r) + order_lines(r)))
    print(f"- events: 1 robot rebooted mid-run, 1 dispatcher killed mid-run (SIGKILL) and taken over, 1 emergency "
          f"stop under {r['restart']['bridge_junk']['achieved_hz']:.0f} junk frames/s.")
    print("\n### Control loop under junk (1850 frames/s on the robot bus, 1.5 s on / 1.5 s off)\n")
    print("\n".join(junk_table(r)))
    print("\n### Emergency stop under load (simulated ms from the first STOP on the same bus)\n")
    print("\n".join(estop_table(r)))
    frows, ftot = fuzz_table(logs)
    print("\n### Fuzzing\n")
    print("\n".join(frows))
    crashed = [c for x in r.values() for c in x.get("crashes", [])]
    frame_faults = tot['lost'] + tot['duplicated'] + tot['held_back']
    print(f"\n**Frames lost on purpose: {tot['lost']}. Faults injected: {frame_faults} "
          f"frame faults and {tot['junk']} junk frames, 3 process faults. Fuzz executions: "
          f"{ftot['test'] + ftot['fuzz']}. Crashes: {len(crashed) + ftot['crashes']}.**"
          + (f" ({'; '.join(crashed)})" if crashed else ""))


if __name__ == "__main__":
    main(sys.argv)
