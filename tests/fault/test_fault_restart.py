"""A robot rebooted mid-run rejoins; a dispatcher restarted mid-run takes the fleet over with a
new plan epoch; an emergency stop reaches every robot while the bus is loaded.

One run through tsc-can-bridge with 1850 junk frames/s (half the bus capacity) on the robot
side all along. The junk's ids of this bus are those of nodes 5-127 and the broadcasts, so it
loads every robot's receive path without addressing the fleet directly, and the test checks
beforehand (--junk-dump) that it holds no well-formed TSC_ESTOP for the fleet (target 0-4): a
junk STOP or CLEAR would be obeyed, like any well-formed command, and the stop timing would
mean nothing. (Seed 6 and 7 hold one within two minutes; seed 8 does not.)

  1. dispatcher A deploys; once it planned, bad input at run time is refused and changes
     nothing (stdin commands with a NaN and an unknown verb, a clients file rewritten with a
     NaN); while the robots drive, robot 3 is killed and started again with the same node id
     (a power cycle: same start pose);
  2. A configures it again and re-plans with it; while the fleet drives that plan, A is killed
     (SIGKILL) and dispatcher B started at once, with another clients file (tests/demo's Fig. 6
     clients), so that its plan moves the fleet again;
  3. B takes over with the epoch after the newest one the robots report, and deploys;
  4. SIGINT to B: it broadcasts TSC_ESTOP STOP; every robot must acknowledge it and report
     ESTOP within the bounds below, then stand still; B exits 0 (every robot confirmed).
"""
import math
import os
import signal
import subprocess
import time

import pytest

import faultlib as fl
from tsc_tools import proto

SPEEDUP = fl.td.SPEEDUP
JUNK = ["--seed", "8", "--junk-rate", str(fl.HALF_BUS_FRAMES_S), "--junk-side", "robot", "--junk-nodes", "5-127"]
LOAD_CHECK_S = 120  # wall seconds of junk checked for well-formed TSC_ESTOP frames (more than the run)
REBOOTED = 3
# Bounds in simulated ms (speed-up 4: 1 ms wall = 4 ms simulated). On the robot bus, from the
# STOP there to the robot's answer: the node acts on a STOP in the tick it reads it and answers
# in that tick (40 ms ticks at 25 Hz), and reports ESTOP in its next TSC_STATUS (every 200 ms)
# or heartbeat; the rest is the guest scheduling the robot on a shared machine. On the host
# bus the bridge's two hops come on top.
ACK_BOUND_MS = 250
STATE_BOUND_MS = 500
HOST_STATE_BOUND_MS = 750
ESTOP_ID = proto.frame_id(proto.message("TSC_ESTOP"))
B_CLIENTS = fl.td.SCEN / "fig6-clients.csv"


def well_formed_estops_in_load():
    out = subprocess.run([str(fl.BRIDGE), "--host", fl.HOST_BUS, "--robot", fl.ROBOT_BUS, "--junk-dump",
                          str(int(LOAD_CHECK_S * fl.HALF_BUS_FRAMES_S))] + JUNK,
                         capture_output=True, text=True, check=True).stdout
    found = []
    for line in out.splitlines():
        frame = line.split()[2]
        fid, _, data = frame.partition("#")
        if len(fid) != 3 or int(fid, 16) != ESTOP_ID or data.startswith("R"):
            continue
        try:
            _, _, v = proto.decode(ESTOP_ID, bytes.fromhex(data))
        except proto.ProtoError:
            continue  # refused by the robots too: load, not a command
        if v["TargetNode"] in (0, 1, 2, 3, 4):
            found.append((line, v))  # a STOP or CLEAR the fleet would obey
    return found


@pytest.fixture(scope="module")
def run():
    assert not well_formed_estops_in_load(), "the load holds a well-formed TSC_ESTOP for the fleet: pick another --seed"
    tag = "restart"
    capture = robot_capture = fleet = a = b = bridge = None
    work = fl.OUT / f"{tag}-input"
    work.mkdir(parents=True, exist_ok=True)
    clients = work / "clients.csv"
    clients.write_text(fl.CLIENTS.read_text())
    args = ["--clients", str(clients), "--robots-file", str(fl.ROBOTS), "--robots", "4"]
    args_b = ["--clients", str(B_CLIENTS)] + args[2:]
    r = {}
    try:
        capture = fl.Capture(fl.OUT / f"{tag}-host-bus.log", fl.HOST_BUS)
        # the robot bus carries the junk: only TSC_ESTOP and the fleet's acks and status
        robot_capture = fl.Capture(fl.OUT / f"{tag}-robot-bus.log", fl.ROBOT_BUS,
                                   ["000:7FF"] + [f"{base + n:03X}:7FF" for base in (0x300, 0x380) for n in (1, 2, 3, 4)])
        fleet = fl.start_fleet(tag)
        time.sleep(fl.ROBOT_STARTUP_S)
        bridge = fl.Bridge(tag, JUNK)
        a = fl.start_dispatch(args, fl.OUT / f"{tag}-A", stdin=subprocess.PIPE)
        assert a.wait_line("] plan ", 60), a.stderr()
        r["bad_input_from"] = a.mark()
        a.send("add 1 nan")
        a.send("jump 1 2")
        tmp = work / "clients.tmp"
        tmp.write_text("x,y\n1,2\n3,nan\n")
        os.replace(tmp, clients)  # a rewrite (new mtime) with a NaN on line 3
        assert a.wait_line("keeping the old clients", 10, r["bad_input_from"]), a.stderr()
        r["reboot_wall"] = time.time()
        fleet_reboot = fl.reboot_robot(fleet, REBOOTED)
        r["old_robot_rc"] = fleet_reboot.returncode
        at = a.wait_line(f"robot {REBOOTED} rebooted", 30) or a.wait_line(f"robot {REBOOTED} is back", 30)
        assert at, a.stderr()
        assert a.wait_line("] plan ", 60, at), a.stderr()
        time.sleep(1.0)  # the fleet drives the new plan
        r["a_killed_wall"] = time.time()
        a.p.kill()
        r["a_rc"] = a.wait(10)
        b = fl.start_dispatch(args_b, fl.OUT / f"{tag}-B")
        assert b.wait_line("] deployed ", 90), b.stderr()
        time.sleep(0.5)
        b.p.send_signal(signal.SIGINT)
        r["b_rc"] = b.wait(30)
        time.sleep(1.0)  # 4 s simulated of the latched fleet, to see it stand still
    except BaseException:
        fl.stop_all(bridge)
        raise
    finally:
        fl.stop_all(a, b, fleet)
        frames, refused = capture.stop() if capture else ([], [])
        robot_frames, _ = robot_capture.stop() if robot_capture else ([], [])
    r.update(frames=frames, refused=refused, robot_frames=robot_frames, a_err=a.stderr() if a else "", b_err=b.stderr() if b else "",
             b_summary=fl.td.load_summary(fl.OUT / f"{tag}-B"), fleet=fleet, bridge=bridge.stop() if bridge else None,
             robots={n: fl.robot_exit_summary(err) for n, (_, err) in fleet.exits.items()})
    return r


def test_the_bus_was_loaded_all_along(run):
    j = run["bridge"]["junk"]["robot"]
    assert j["achieved_hz"] >= 0.9 * fl.HALF_BUS_FRAMES_S, j
    assert j["sent"] > 10 * fl.HALF_BUS_FRAMES_S, j  # more than 10 s of it
    for node, r in run["robots"].items():
        assert r is not None and r["refused"] > 100, (node, r)  # the broadcast junk reached every node


def test_bad_input_at_run_time_is_refused_and_changes_nothing(run):
    lines = run["a_err"].splitlines()[run["bad_input_from"]:]
    text = "\n".join(lines)
    assert "stdin: '1 nan' is not two numbers" in text, text
    assert "stdin: unknown command 'jump'" in text, text
    assert "clients.csv:3" in text and "keeping the old clients" in text, text
    assert "clients file rewritten" not in text and "added client" not in text, text


def test_the_rebooted_robot_rejoined(run):
    err = run["a_err"]
    marks = [err.find(m) for m in (f"robot {REBOOTED} rebooted", f"robot {REBOOTED} is back") if m in err]
    assert marks, err
    after = err[min(marks):]
    assert f"robot {REBOOTED} configured" in after, after
    plan = next(line for line in after.splitlines() if "] plan " in line)
    assert " 4 robots" in plan, plan
    # on the bus: after its reboot (a heartbeat in BOOT) robot 3 acknowledged a waypoint of A's new epoch
    beats = [(t, v) for t, name, node, v in run["frames"] if name == "TSC_ROBOT_HEARTBEAT" and node == REBOOTED]
    t_boot = next(t for t, v in beats if t > run["reboot_wall"] and v["State"] == 0)
    acks = [(t, v) for t, name, node, v in run["frames"]
            if name == "TSC_WAYPOINT_ACK" and node == REBOOTED and t > t_boot and v["Result"] == 0]
    assert acks, "robot 3 acknowledged no waypoint after its reboot"
    assert acks[0][1]["PlanEpoch"] >= 2
    # and B deployed it like the others
    robots = {x["id"]: x for x in run["b_summary"]["robots"]}
    assert robots[REBOOTED]["clients"] > 0 and robots[REBOOTED]["role"] == "ready", robots[REBOOTED]


def test_the_restarted_dispatcher_took_over_with_a_new_epoch(run):
    assert run["a_rc"] == -9
    status = {}
    for t, name, node, v in run["frames"]:
        if name == "TSC_STATUS" and t < run["a_killed_wall"]:
            status[node] = v["State"]
    assert sum(st == 2 for st in status.values()) >= 2, status  # A died with the fleet driving (TRACKING)
    before = [v["PlanEpoch"] for t, name, _, v in run["frames"]
              if name == "TSC_ROBOT_HEARTBEAT" and t < run["a_killed_wall"]]
    newest = max(before)
    assert newest >= 2  # A's first plan and its re-plan after the reboot
    s = run["b_summary"]
    plans = [e for e in s["events"] if e["type"] == "plan"]
    assert plans and plans[0]["detail"].startswith(f"epoch {newest + 1}:"), plans[:1]
    assert s["deployed"] is True
    assert {r["id"] for r in s["robots"]} == {1, 2, 3, 4}
    assert sum(r["clients"] for r in s["robots"]) == len(s["clients"])
    # B's plan moved every robot: it drove to B's waypoint and stopped there
    for r in s["robots"]:
        last = r["waypoints"][-1]
        assert last["epoch"] == newest + 1 or (last["epoch"] - newest - 1) & 0xFFFF < 0x8000, r
        assert math.hypot(r["final"][0] - last["x"], r["final"][1] - last["y"]) <= 0.06, r
        assert math.hypot(r["final"][0] - r["start"][0], r["final"][1] - r["start"][1]) > 0.3, r


def stop_latencies(frames, speedup):
    """Per robot, simulated ms from the first well-formed STOP in `frames` to the robot's first
    OK TSC_ACK of a TSC_ESTOP and its first report of State ESTOP after it."""
    stops = [t for t, name, _, v in frames if name == "TSC_ESTOP" and v["Command"] == 1 and v["TargetNode"] == 0]
    assert stops, "no STOP"
    t0 = stops[0]
    out = {}
    for node in (1, 2, 3, 4):
        ack = next(t for t, name, n, v in frames if n == node and name == "TSC_ACK" and t >= t0
                   and v["Function"] == 0 and v["Result"] == 0)
        state = next(t for t, name, n, v in frames if n == node and t >= t0
                     and name in ("TSC_STATUS", "TSC_ROBOT_HEARTBEAT") and v["State"] == 4)
        out[node] = dict(ack_ms=1e3 * (ack - t0) * speedup, estop_state_ms=1e3 * (state - t0) * speedup)
    return t0, out


def test_the_emergency_stop_reached_every_robot_under_load(run):
    assert run["b_rc"] == 0, run["b_err"]  # B saw every robot confirm the stop
    frames = run["frames"]
    t0, at_host = stop_latencies(frames, SPEEDUP)
    _, at_robots = stop_latencies(run["robot_frames"], SPEEDUP)
    for node in (1, 2, 3, 4):
        ack = t0 + at_host[node]["ack_ms"] / 1e3 / SPEEDUP
        poses = [(v["X_m"], v["Y_m"]) for t, name, n, v in frames if n == node and name == "TSC_POSE" and t > ack]
        assert len(poses) > 5, node
        assert max(math.hypot(x - poses[0][0], y - poses[0][1]) for x, y in poses) < 0.002, node
        assert run["robots"][node]["state"] == "ESTOP", run["robots"][node]
    stops = [t for t, name, _, v in frames if name == "TSC_ESTOP" and v["Command"] == 1]
    fl.write_result("restart", {"estop": at_robots, "estop_host_bus": at_host, "stop_frames": len(stops),
                                "bridge_junk": run["bridge"]["junk"]["robot"],
                                "b_first_plan": [e["detail"] for e in run["b_summary"]["events"] if e["type"] == "plan"][0],
                                "robots": run["robots"],
                                "crashes": fl.crashes(run["fleet"], [("dispatcher B", run["b_rc"])])})
    for node in (1, 2, 3, 4):
        assert at_robots[node]["ack_ms"] <= ACK_BOUND_MS, (node, at_robots)
        assert at_robots[node]["estop_state_ms"] <= STATE_BOUND_MS, (node, at_robots)
        assert at_host[node]["estop_state_ms"] <= HOST_STATE_BOUND_MS, (node, at_host)
