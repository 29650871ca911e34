"""Junk frames at half the bus capacity: the control loops keep their rate, nothing crashes.

The bridge puts 1850 random frames/s (half of 500 kbit/s in 8-byte frames) on the robot-side
bus during a deployment: half of them with ids of this bus at nodes 1-8 (so the four robots
get commands with random contents, and broadcasts), the rest other ids, extended and remote
frames. A vcan has no bitrate, so the rate is generated, not limited by the bus. The junk
runs 1.5 s, pauses 1.5 s, and so on, so the loaded and the quiet periods of one run can be
compared under the same machine load (the build machine is shared).

The loop rate is measured three ways: the robots' own count of late ticks (exit line; and
TSC_DIAG.LoopOverruns on the bus, per period), and the TSC_POSE period measured from kernel
timestamps on the host bus, where the bridge forwards only real robot frames (the junk it
injects on the robot side never crosses it). A late tick pauses the SIL robot's simulated
clock, so lateness shows as a longer wall-clock period.
"""
import statistics

import pytest

import faultlib as fl

SPEEDUP = fl.td.SPEEDUP
LOOP_HZ = fl.td.LOOP_HZ
ON_S = OFF_S = 1.5
MARGIN_S = 0.1  # samples this close to a switch are left out
JUNK = ["--seed", "5", "--junk-rate", str(fl.HALF_BUS_FRAMES_S), "--junk-side", "robot", "--junk-nodes", "1-8",
        "--junk-on-ms", str(int(ON_S * 1000)), "--junk-off-ms", str(int(OFF_S * 1000))]
RUN_S = 40  # simulated seconds of dispatching (10 s wall)


@pytest.fixture(scope="module")
def runs(clean_run):
    return dict(clean=clean_run, junk=fl.deploy("junk", JUNK, ["--timeout", str(RUN_S)]))


def period_of(t, start):
    """'junk', 'quiet' or None (near a switch) for a wall-clock time t (s, unix)."""
    x = (t - start) % (ON_S + OFF_S)
    if MARGIN_S <= x <= ON_S - MARGIN_S:
        return "junk"
    if ON_S + MARGIN_S <= x <= ON_S + OFF_S - MARGIN_S:
        return "quiet"
    return None


def unwrap(counters):
    """8-bit counters in arrival order to integers (a vcan in a 2-CPU guest may swap two frames)."""
    out = []
    for c in counters:
        if not out:
            out.append(c)
            continue
        step = (c - out[-1]) & 0xFF
        out.append(out[-1] + (step - 256 if step >= 128 else step))
    return out


def telemetry_figures(frames, start):
    """Per node and period kind: wall-clock TSC_POSE periods (ms) between consecutive counters,
    poses missing, and loop overruns per second from consecutive TSC_DIAG."""
    poses, diags = {}, {}
    for t, name, node, v in frames:
        if name == "TSC_POSE":
            poses.setdefault(node, []).append((t, int(v["Counter"])))
        elif name == "TSC_DIAG" and v["DiagPage"] == 1:  # page LINK
            diags.setdefault(node, []).append((t, int(v["LoopOverruns"])))
    fig = {}
    for node, rows in sorted(poses.items()):
        counts = unwrap([c for _, c in rows])
        missing = counts[-1] - counts[0] + 1 - len(set(counts))
        per = {"junk": [], "quiet": []}
        for (t0, _), (t1, _), c0, c1 in zip(rows, rows[1:], counts, counts[1:]):
            kind = period_of(t0, start)
            if c1 == c0 + 1 and kind is not None and kind == period_of(t1, start):
                per[kind].append(1e3 * (t1 - t0))
        over = {"junk": [0, 0.0], "quiet": [0, 0.0]}
        d = diags.get(node, [])
        for (t0, n0), (t1, n1) in zip(d, d[1:]):
            kind = period_of(t0, start)
            if kind is not None and kind == period_of(t1, start) and n1 < 65535:
                over[kind][0] += n1 - n0
                over[kind][1] += t1 - t0
        fig[node] = dict(poses=len(rows), poses_missing=missing)
        for kind in ("junk", "quiet"):
            p = sorted(per[kind])
            fig[node][kind] = dict(
                pose_periods=len(p), pose_period_wall_ms_mean=statistics.fmean(p),
                pose_period_wall_ms_median=statistics.median(p), pose_period_wall_ms_p99=p[int(0.99 * (len(p) - 1))],
                pose_period_wall_ms_max=p[-1], overruns=over[kind][0], overruns_per_s=over[kind][0] / over[kind][1])
    return fig


def test_nothing_crashed(runs):
    run = runs["junk"]
    for node, (rc, err) in run["fleet"].exits.items():
        assert rc == 0, (node, err)
        assert run["robots"][node] is not None, (node, err)  # it printed its exit line: a clean stop
    assert run["rc"] in (0, 1), run["err"]  # the dispatcher ended by itself, not by a signal
    assert run["bridge"]["to_host"]["received"] > 0


def test_the_junk_was_sent_at_half_the_bus_capacity_and_reached_the_robots(runs):
    j = runs["junk"]["bridge"]["junk"]["robot"]
    assert j["achieved_hz"] >= 0.9 * fl.HALF_BUS_FRAMES_S, j
    assert j["ours"] > 0 and j["others"] > 0 and j["ext"] > 0 and j["rtr"] > 0, j
    for node, r in runs["junk"]["robots"].items():
        clean = runs["clean"]["robots"][node]
        # frames through the robot's kernel filter, and refused by its node: far more than without junk
        assert r["rx"] > 2 * clean["rx"], (node, r, clean)
        assert r["refused"] > clean["refused"] + 50, (node, r, clean)


def test_the_control_loop_kept_its_rate(runs):
    run = runs["junk"]
    fig = telemetry_figures(run["telemetry"], run["bridge"]["start_unix_s"])
    s = run["summary"]
    fl.write_result("junk", {
        "telemetry": fig, "robots": run["robots"], "loss_free_robots": runs["clean"]["robots"],
        "bridge_junk": run["bridge"]["junk"]["robot"], "dispatcher_exit": run["rc"],
        "deployed": bool(s and s["deployed"]), "crashes": fl.crashes(run["fleet"], [("dispatcher", run["rc"])]),
        "dispatcher_event_counts": {t: sum(e["type"] == t for e in s["events"]) for t in {e["type"] for e in s["events"]}}
        if s else {},
    })
    nominal_ms = 100.0 / SPEEDUP  # the DBC's 100 ms of simulated time, in wall time
    for node, f in fig.items():
        j, q = f["junk"], f["quiet"]
        assert j["pose_periods"] > 50 and q["pose_periods"] > 50, (node, f)
        # junk does not stretch the pose period beyond the quiet one (a loaded guest may make
        # the quiet periods the slower ones: one-sided), and the median stays the nominal one
        assert j["pose_period_wall_ms_mean"] < 1.1 * q["pose_period_wall_ms_mean"], (node, f)
        assert abs(j["pose_period_wall_ms_median"] - nominal_ms) < 0.2 * nominal_ms, (node, f)
        # late ticks: no more under junk than in the quiet periods, beyond the guest's noise
        assert j["overruns_per_s"] <= 2.0 * q["overruns_per_s"] + 3.0, (node, f)
        assert f["poses_missing"] <= 0.01 * f["poses"], (node, f)
        r = run["robots"][node]
        assert r["tx_dropped"] == 0, (node, r)
        assert r["loop_overruns"] < 0.05 * r["t_s"] * LOOP_HZ, (node, r)
