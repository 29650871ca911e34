"""tsc-dispatch with SIL robots on a real vcan bus (run inside tools/vcan-run: make test-dispatch).

Every robot is a build/firmware/tsc-robot-sil process (the robot firmware on the simulated base,
ideal unicycle profile), every run is checked from what tsc-dispatch logs (summary.json,
trajectories.csv, bus.log) and, where it matters, from an independent candump capture and the
robots' own trajectory files. The scenarios are the committed CSVs of tests/demo/scenarios.
Every run with avoidance on (the default) is also checked for separation: no two robots'
centres closer than their footprints plus CLEARANCE_M (`assert_separated`).
"""
import csv
import math
import os
import signal
import subprocess
import time

import pytest

from tsc_tools import separation

from dispatchkit import (  # noqa: F401
    DISPATCH,
    SCEN,
    OUT,
    CHANNEL,
    SPEEDUP,
    WATCHDOG_S,
    TRAJ_PERIOD_S,
    LOOP_HZ,
    KEY,
    all_reported,
    reported,
    CLEARANCE_M,
    SUMMARY_KEYS,
    ROBOT_KEYS,
    WAYPOINT_KEYS,
    read_clients,
    H_of,
    Fleet,
    assert_separated,
    Dispatch,
    load_summary,
    tsc_plan_H,
    read_bus_log,
)


# ---- the Fig. 4 scenario, direct mode ------------------------------------------------------

@pytest.fixture(scope="module")
def fig4():
    log = OUT / "fig4"
    fleet = Fleet("fig4", "fig4")
    d = Dispatch(["--clients", str(SCEN / "fig4-clients.csv"), "--robots-file", str(SCEN / "fig4-robots.csv"),
                  "--robots", "4", "--mode", "direct", "--method", "global", "--until-deployed", "--timeout", "120"],
                 log)
    rc = d.wait(90)
    fleet.stop()
    return dict(rc=rc, err=d.stderr(), log=log, summary=load_summary(log), fleet=fleet)


def test_fig4_deploys(fig4):
    assert fig4["rc"] == 0, fig4["err"]
    s = fig4["summary"]
    assert s["deployed"] is True
    assert s["deployment_time_s"] > 0
    assert {r["id"] for r in s["robots"]} == {1, 2, 3, 4}
    for r in s["robots"]:
        assert r["state"] == "HOLD", r
        assert r["waypoints"] and r["waypoints"][-1]["final"] is True
        last = r["waypoints"][-1]
        assert math.hypot(r["final"][0] - last["x"], r["final"][1] - last["y"]) <= 0.05 + 0.01
    for node, (rc, err) in fig4["fleet"].exits.items():
        assert rc == 0, f"robot {node}: {err}"


def test_fig4_fastest_robot_serves_more_clients_than_the_slowest(fig4):
    s = fig4["summary"]
    by_id = {r["id"]: r for r in s["robots"]}
    speeds = sorted(by_id.values(), key=lambda r: r["speed"])
    assert speeds[-1]["clients"] > speeds[0]["clients"], [(r["id"], r["speed"], r["clients"]) for r in speeds]
    assert sum(r["clients"] for r in s["robots"]) == len(s["clients"])
    assert sorted(set(s["assignment"])) == [1, 2, 3, 4]
    assert [s["assignment"].count(i) for i in (1, 2, 3, 4)] == [by_id[i]["clients"] for i in (1, 2, 3, 4)]


def test_fig4_final_H_matches_tsc_plan(fig4):
    s = fig4["summary"]
    clients = [tuple(c) for c in s["clients"]]
    assert clients == read_clients(SCEN / "fig4-clients.csv")
    robots = sorted(s["robots"], key=lambda r: r["id"])
    H_here = H_of(clients, [r["final"][:2] for r in robots], [r["speed"] for r in robots])
    assert abs(H_here - s["H_final_s"]) <= 1e-6 * H_here
    H_plan = tsc_plan_H(SCEN / "fig4-clients.csv", SCEN / "fig4-robots.csv", "global")
    assert abs(H_here - H_plan) <= 0.01 * H_plan, (H_here, H_plan)
    measured = [h[1] for h in s["H"]]
    assert measured[0] > 2 * measured[-1]  # from the corner to the optimum


def test_fig4_keeps_every_pair_apart(fig4):
    """From the robots' true poses, from the poses the dispatcher logged (trajectories.csv,
    its clock), and as the dispatcher itself measured it (summary.json)."""
    truth = assert_separated(fig4["fleet"].true_tracks(), "true poses")
    logged = assert_separated(separation.read_run_tracks(fig4["log"] / "trajectories.csv"), "trajectories.csv")
    s = fig4["summary"]
    assert s["min_separation"]["source"] == "measured poses"
    assert s["min_separation_m"] >= 2 * separation.DEFAULT_RADIUS_M + CLEARANCE_M, s["min_separation"]
    assert abs(truth.distance_m - logged.distance_m) < 0.05, (truth, logged)  # odometry and truth agree


def test_fig4_logs_follow_their_formats(fig4):
    s = fig4["summary"]
    assert SUMMARY_KEYS <= set(s)
    assert s["mode"] == "direct" and s["method"] == "global" and s["speedup"] == SPEEDUP
    for r in s["robots"]:
        assert ROBOT_KEYS <= set(r)
        assert len(r["start"]) == 3 and len(r["final"]) == 3
        for w in r["waypoints"]:
            assert WAYPOINT_KEYS <= set(w)
    for e in s["events"]:
        assert set(e) == {"t", "type", "id", "detail"}
    assert all(len(h) == 3 for h in s["H"])
    with open(fig4["log"] / "trajectories.csv") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0].keys()) == ["t", "id", "x", "y", "theta", "state"]
    assert {int(r["id"]) for r in rows} == {1, 2, 3, 4}
    assert all(float(a["t"]) <= float(b["t"]) for a, b in zip(rows, rows[1:]))
    frames, refused = read_bus_log(fig4["log"] / "bus.log")
    assert not refused, refused[:3]
    names = {f[1] for f in frames}
    assert {"TSC_HOST_HEARTBEAT", "TSC_CONFIG", "TSC_ACK", "TSC_WAYPOINT", "TSC_WAYPOINT_ACK", "TSC_POSE",
            "TSC_STATUS", "TSC_ROBOT_HEARTBEAT"} <= names
    # the host heartbeat at its fixed 10 Hz of simulated time, from start to end
    beats = [f[0] for f in frames if f[1] == "TSC_HOST_HEARTBEAT"]
    gaps = sorted(b - a for a, b in zip(beats, beats[1:]))
    assert abs(gaps[len(gaps) // 2] - 0.1 / SPEEDUP) < 0.2 * 0.1 / SPEEDUP
    assert gaps[-1] < WATCHDOG_S / SPEEDUP, "a heartbeat gap longer than the robots' watchdog"
    assert not [f for f in frames if f[1] == "TSC_STATUS" and f[3]["State"] == 5], "a robot's watchdog tripped"
    # every waypoint of the summary went over the wire
    sent = {(f[2], f[3]["PlanEpoch"], f[3]["Seq"]) for f in frames if f[1] == "TSC_WAYPOINT"}
    assert {(r["id"], w["epoch"], w["seq"]) for r in s["robots"] for w in r["waypoints"]} <= sent


# ---- faults ----------------------------------------------------------------------------------

def test_killed_robot_clients_go_to_the_rest():
    log = OUT / "kill-robot"
    fleet = Fleet("fig4-small", "kill-robot")
    d = Dispatch(["--clients", str(SCEN / "fig4-small-clients.csv"), "--robots-file",
                  str(SCEN / "fig4-small-robots.csv"), "--robots", "4", "--until-deployed", "--timeout", "120"], log)
    try:
        assert d.wait_line("] plan ", 30), d.stderr()
        time.sleep(1.0 / SPEEDUP)
        fleet.kill(4)
        rc = d.wait(90)
    finally:
        fleet.stop()
    assert rc == 0, d.stderr()
    s = load_summary(log)
    assert s["deployed"] is True
    assert any(e["type"] == "lost" and e["id"] == 4 for e in s["events"]), s["events"]
    assert len(s["assignment"]) == len(s["clients"])
    assert set(s["assignment"]) <= {1, 2, 3}
    by_id = {r["id"]: r for r in s["robots"]}
    assert by_id[4]["clients"] == 0 and by_id[4]["role"] == "lost"
    assert sum(by_id[i]["clients"] for i in (1, 2, 3)) == len(s["clients"])
    assert s["epochs"] >= 2
    assert_separated(fleet.true_tracks([1, 2, 3]), "true poses of the survivors")  # robot 4's file died with it


def test_killed_dispatcher_every_robot_stops_then_a_new_one_takes_over():
    tag = OUT / "kill-dispatcher"
    tag.mkdir(parents=True, exist_ok=True)
    dump_path = tag / "candump.log"
    dump = subprocess.Popen(["candump", "-L", CHANNEL], stdout=open(dump_path, "w"), stderr=subprocess.PIPE)
    fleet = Fleet("fig4-small", "kill-dispatcher")
    args = ["--clients", str(SCEN / "fig4-small-clients.csv"), "--robots-file", str(SCEN / "fig4-small-robots.csv"),
            "--robots", "4"]
    try:
        first = Dispatch(args)
        assert first.wait_line("] plan ", 30), first.stderr()
        # the fleet on its way (two robots TRACKING) before the host dies; how long the
        # waypoints take to be authenticated and acknowledged depends on the machine's load
        moving_by = time.monotonic() + 30.0
        while time.monotonic() < moving_by and len(reported(dump_path, 2)) < 2:
            time.sleep(0.05)
        killed_s = time.monotonic()  # the robots' wall_s clock
        first.p.kill()
        first.wait(10)
        time.sleep(6.0 / SPEEDUP)  # 6 s of simulated time without a host
        # candump may lag on a loaded guest (it drops what it has not read when stopped):
        # stop it only once it has written every robot's SAFE_STOP, 30 s at most
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and not all_reported(dump_path, 5, (1, 2, 3, 4)):
            time.sleep(0.25)
        dump.send_signal(signal.SIGINT)
        dump.wait(5)
        second = Dispatch(args + ["--until-deployed", "--timeout", "120"], tag / "second")
        rc2 = second.wait(90)
    finally:
        fleet.stop()
        if dump.poll() is None:
            dump.kill()
    frames, refused = read_bus_log(dump_path)
    assert not refused
    last_beat = max(t for t, name, _, _ in frames if name == "TSC_HOST_HEARTBEAT")
    moving = 0
    for node in (1, 2, 3, 4):
        states = [(t, v["State"]) for t, name, nd, v in frames if nd == node and name == "TSC_STATUS"]
        moving += any(st == 2 for t, st in states if t < last_beat)  # TRACKING
        stopped = [t for t, st in states if st == 5 and t > last_beat]  # SAFE_STOP
        assert stopped, f"robot {node} never reported SAFE_STOP"
        # within its watchdog timeout of the host's death, in the robot's own simulated time (on
        # a loaded guest its clock pauses, so wall time says nothing): from the first row of its
        # record after the kill (on the shared monotonic clock) to its first SAFE_STOP row
        rows = fleet.traj(node)
        t_kill = next(r["t"] for r in rows if r["wall_s"] >= killed_s)
        t_stop = next(r["t"] for r in rows if r["state"] == "SAFE_STOP")
        assert t_stop - t_kill <= WATCHDOG_S + TRAJ_PERIOD_S + 1.0 / LOOP_HZ + 1e-6, (node, t_stop - t_kill)
        poses = [(v["X_m"], v["Y_m"]) for t, name, nd, v in frames
                 if nd == node and name == "TSC_POSE" and t > stopped[0]]
        assert len(poses) > 10
        assert max(math.hypot(x - poses[0][0], y - poses[0][1]) for x, y in poses) < 0.002
        # the robot's own record (true pose, simulated time) agrees: still after SAFE_STOP
        rows = fleet.traj(node)
        first = next(i for i, r in enumerate(rows) if r["state"] == "SAFE_STOP")
        after = []
        for r in rows[first:]:
            if r["state"] != "SAFE_STOP":
                break  # the second dispatcher's heartbeat released it
            after.append(r)
        assert len(after) > 10
        assert max(math.hypot(r["x"] - after[0]["x"], r["y"] - after[0]["y"]) for r in after) < 0.002
    assert moving >= 2, "the host died before the fleet moved"
    assert_separated(fleet.true_tracks(), "true poses, both dispatchers and the stop between")
    # the second dispatcher: one epoch past the newest the robots report
    old_epoch = max(v["PlanEpoch"] for _, name, _, v in frames if name == "TSC_ROBOT_HEARTBEAT")
    assert old_epoch >= 1
    assert rc2 == 0, second.stderr()
    s = load_summary(tag / "second")
    plans = [e for e in s["events"] if e["type"] == "plan"]
    assert plans[0]["detail"].startswith(f"epoch {old_epoch + 1}:"), plans[0]
    assert s["deployed"] is True


# ---- paper mode, clients changing, SIGINT -------------------------------------------------------

def test_paper_mode_sends_one_waypoint_per_iteration():
    """Paper mode iterates to where tsc-plan --method paper ends under deliberate CPU load: two
    busy loops (`yes`, at the fleet's priority) on the guest's two CPUs for the whole run, and
    the host stopping the whole fleet and the dispatcher for 1.5 s of wall time (6 s
    simulated, past the 3 s lost timeout) in the middle: every clock pauses, no robot is lost,
    the plan is the same. The robots' watchdog is 4 s simulated (1 s of wall time) here, not 2:
    the busy loops starve the guest's processes for longer than the default now and then, and
    a robot tripping its watchdog (SAFE_STOP, a re-plan) is not what this test is about."""
    log = OUT / "paper"
    load = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(2)]
    try:
        fleet = Fleet("fig4-small", "paper")
        d = Dispatch(["--clients", str(SCEN / "fig4-small-clients.csv"), "--robots-file",
                      str(SCEN / "fig4-small-robots.csv"), "--robots", "4", "--mode", "paper", "--until-deployed",
                      "--timeout", "200", "--watchdog-ms", "4000"], log)
        stalled = d.wait_line("iteration 2:", 60.0) > 0
        if stalled:
            procs = [d.p] + list(fleet.procs.values())
            for p in procs:
                p.send_signal(signal.SIGSTOP)
            time.sleep(1.5)
            for p in procs:
                p.send_signal(signal.SIGCONT)
        rc = d.wait(150)
        fleet.stop()
        busy = [p.poll() is None for p in load]
    finally:
        for p in load:
            p.kill()
            p.wait()
    assert busy == [True, True], "the load did not last the run"
    assert rc == 0, d.stderr()
    assert stalled, d.stderr()
    s = load_summary(log)
    assert s["mode"] == "paper" and s["method"] == "paper"
    assert not [e for e in s["events"] if e["type"] == "lost"], "a stalled host lost a robot"
    assert "simulated time paused" in d.out and float(d.out.split("time paused ")[1].split(" s")[0]) >= 1.0, d.out
    epoch = s["epoch"]
    assert epoch == 1, "a re-plan restarted the iteration"
    iterations = [e for e in s["events"] if e["type"] == "iteration" and e["detail"].startswith(f"epoch {epoch} ")
                  and "moved" in e["detail"]]
    assert iterations and "final" in iterations[-1]["detail"]
    for r in s["robots"]:
        w = [x for x in r["waypoints"] if x["epoch"] == epoch]
        assert len(w) == len(iterations) + 1
        assert [x["seq"] for x in w] == list(range(len(w)))
        assert [x["final"] for x in w] == [False] * (len(w) - 1) + [True]
        assert all(a["t"] <= b["t"] for a, b in zip(w, w[1:]))
    # Step 3 iterates from the iterates the robots reached (within the arrival radius), so the
    # epoch is tsc-plan's own iteration: the same final H, to within the arrival radius.
    assert_separated(fleet.true_tracks(), "true poses")
    H_paper = tsc_plan_H(SCEN / "fig4-small-clients.csv", SCEN / "fig4-small-robots.csv", "paper")
    assert abs(s["H_final_s"] - H_paper) <= 0.01 * H_paper, (s["H_final_s"], H_paper)
    assert abs(s["H_planned_s"] - H_paper) <= 0.01 * H_paper, (s["H_planned_s"], H_paper)


def test_clients_change_while_running_then_sigint_stops_the_fleet():
    log = OUT / "clients-change"
    work = OUT / "clients-change-input"
    work.mkdir(parents=True, exist_ok=True)
    clients = work / "clients.csv"
    clients.write_text((SCEN / "fig6-clients.csv").read_text())
    fleet = Fleet("fig4-small", "clients-change")
    d = Dispatch(["--clients", str(clients), "--robots-file", str(SCEN / "fig4-small-robots.csv"), "--robots", "4",
                  "--tolerance", "0.1"], log, stdin=subprocess.PIPE)
    try:
        assert d.wait_line("] deployed ", 60), d.stderr()
        d.send("add 9 9 5")
        at = d.wait_line("added client 50 at (9.000, 9.000) w 5: 51 clients", 10)
        assert at, d.stderr()
        assert d.wait_line("] plan ", 20, at), d.stderr()
        d.send("remove 999")
        assert d.wait_line("no client 999", 10)
        tmp = work / "clients.tmp"
        tmp.write_text("x,y\n8,1\n8,2\n9,1\n")
        os.replace(tmp, clients)  # a rewrite (new mtime)
        at = d.wait_line("clients file rewritten: 3 clients", 10)
        assert at, d.stderr()
        assert d.wait_line("] plan ", 20, at), d.stderr()
        d.p.send_signal(signal.SIGINT)
        rc = d.wait(20)
    finally:
        fleet.stop()
    assert rc == 0, d.stderr()
    s = load_summary(log)
    types = [e["type"] for e in s["events"]]
    assert types.count("clients") == 2 and "stop" in types and "stopped" in types
    assert [c[:2] for c in s["clients"]] == [[8, 1], [8, 2], [9, 1]]
    for r in s["robots"]:
        assert r["state"] == "ESTOP", r
    assert_separated(fleet.true_tracks(), "true poses")


# ---- refusals -------------------------------------------------------------------------------------

def run_dispatch(args, timeout=30):
    return subprocess.run([str(DISPATCH)] + args + ["--key-file", str(KEY)], capture_output=True, text=True,
                          timeout=timeout)


def test_bad_clients_file_is_refused():
    bad = OUT / "bad-clients.csv"
    bad.write_text("x,y\n1,2\n3,abc\n")
    r = run_dispatch(["--can", CHANNEL, "--clients", str(bad)])
    assert r.returncode == 2
    assert "bad-clients.csv:3" in r.stderr and "'y'" in r.stderr, r.stderr


def test_missing_interface_is_refused():
    r = run_dispatch(["--can", "nosuch0", "--clients", str(SCEN / "fig6-clients.csv")])
    assert r.returncode == 1
    assert "'nosuch0'" in r.stderr and "no such interface" in r.stderr, r.stderr


def test_zero_robots_is_refused():
    r = run_dispatch(["--can", CHANNEL, "--clients", str(SCEN / "fig6-clients.csv"), "--robots", "0"])
    assert r.returncode == 2
    assert "--robots 0" in r.stderr, r.stderr
    r = run_dispatch(["--can", CHANNEL, "--clients", str(SCEN / "fig6-clients.csv"), "--robots", "2",
                      "--discover-timeout", "2", "--speedup", "4"])
    assert r.returncode == 3
    assert "no robot answered within 2.0 s" in r.stderr, r.stderr
