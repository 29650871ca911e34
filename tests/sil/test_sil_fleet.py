"""Four SIL robots on one real vcan bus, driven by a scripted host on python-can.

Runs inside tools/vcan-run (see `make test-sil`). Each robot must announce itself, accept
its configuration (and refuse a bad one with the reason), acknowledge its waypoints, track
at its constant speed, pass its intermediate waypoint and stop at the final one within the
arrival radius, and report all of it; no two robots may come closer than their footprints
and half the default margin (from their true poses and from the poses they broadcast); a
candump -L capture of the whole run must decode against proto/tsc.dbc with zero unknown or
undecodable frames.
"""
import math
import signal
import subprocess
import time

import can
import pytest

from tsc_tools import separation
from dispatchkit import assert_separated, read_bus_log
from silhost import CHANNEL, EPOCH, OUT, ROBOT, SPEEDUP, Host, read_traj

ARRIVAL_M = 0.02  # the node's default (TSC_REG_DEFAULT_ARRIVAL_M)

# node id: (start pose, speed m/s, intermediate waypoint, final waypoint), Kobuki profile.
# The paths keep clear of each other (the straight legs of two robots at least 0.8 m apart and
# stops), so that no robot's safety filter has cause to act: the tests below measure the node
# alone (speed, waypoints, stops); the peer-avoidance scenarios are in test_sil_safety.py.
FLEET = {
    1: ((0.0, 0.0, 0.0), 0.20, (0.8, 0.3), (1.2, 1.0)),
    2: ((3.0, 0.0, math.pi / 2), 0.30, (3.2, 1.0), (2.4, 1.8)),
    3: ((0.0, 3.0, -math.pi / 2), 0.40, (1.0, 2.2), (1.6, 3.0)),
    4: ((3.0, 3.0, math.pi), 0.50, (2.4, 3.5), (3.0, 3.9)),
}


def sim_s(wall_s):
    return wall_s * SPEEDUP


@pytest.fixture(scope="module")
def run():
    """The whole scripted run; the tests below check its record."""
    assert ROBOT.exists(), f"{ROBOT} is missing: run 'make all'"
    OUT.mkdir(parents=True, exist_ok=True)
    dump_path = OUT / "candump.log"
    dump = subprocess.Popen(["candump", "-L", CHANNEL], stdout=open(dump_path, "w"), stderr=subprocess.PIPE)
    bus = can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True)
    host = Host(bus)
    robots = {}
    record = dict(acks={}, config_acks={}, bad_config=None, host=host, dump=dump_path, traj={})
    try:
        t_start = time.monotonic()
        for node, (pose, _, _, _) in FLEET.items():
            traj = OUT / f"robot{node}.csv"
            record["traj"][node] = traj
            robots[node] = subprocess.Popen(
                [str(ROBOT), "--can", CHANNEL, "--node", str(node), "--pose", "%g,%g,%g" % pose,
                 "--speedup", str(SPEEDUP), "--traj", str(traj), "--traj-period", "0.05", "--quiet", "--insecure"],
                stderr=subprocess.PIPE, text=True)
        # 1. Every robot announces itself (State BOOT first), then goes IDLE.
        assert host.wait_for(lambda: all(host.seen("TSC_ROBOT_HEARTBEAT", n) for n in FLEET), 10.0), \
            "not every robot announced itself"
        record["first_heartbeat"] = {n: host.seen("TSC_ROBOT_HEARTBEAT", n)[0][1] for n in FLEET}
        assert host.wait_for(lambda: all(any(v["State"] == 1 for _, v in host.seen("TSC_ROBOT_HEARTBEAT", n))
                                         for n in FLEET), 10.0)
        # 2. Configuration: a refused page first (no turning authority), then the real one.
        t0 = time.monotonic()
        host.send("TSC_CONFIG", dict(Page=0, Speed_m_s=0.65, Profile=0, OmegaMax_rad_s=0, LoopRate_Hz=100), 1)
        got = host.wait_for(lambda: host.seen("TSC_ACK", 1, t0), 5.0)
        record["bad_config"] = got[-1][1] if got else None
        for node, (_, speed, _, _) in FLEET.items():
            t0 = time.monotonic()
            host.send("TSC_CONFIG", dict(Page=0, Speed_m_s=speed, Profile=0, OmegaMax_rad_s=0, LoopRate_Hz=100), node)
            got = host.wait_for(lambda: host.seen("TSC_ACK", node, t0), 5.0)
            record["config_acks"][node] = got[-1][1] if got else None
        # 3. Waypoints: an intermediate one and a final one each.
        t_plan = time.monotonic()
        for node, (_, _, mid, final) in FLEET.items():
            host.send("TSC_WAYPOINT", dict(PlanEpoch=EPOCH, Seq=0, Final=0, X_m=mid[0], Y_m=mid[1]), node)
            host.send("TSC_WAYPOINT", dict(PlanEpoch=EPOCH, Seq=1, Final=1, X_m=final[0], Y_m=final[1]), node)
        for node in FLEET:
            got = host.wait_for(lambda: len(host.seen("TSC_WAYPOINT_ACK", node, t_plan)) >= 2, 5.0)
            record["acks"][node] = [v for _, v in host.seen("TSC_WAYPOINT_ACK", node, t_plan)]
        # 4. Wait until every robot reports HOLD at its final waypoint, then a little more.
        def all_hold():
            since = time.monotonic() - 1.0 / SPEEDUP
            return all(any(v["State"] == 3 and v["Seq"] == 1 and v["Final"] == 1
                           for _, v in host.seen("TSC_STATUS", n, since)) for n in FLEET)
        record["all_hold"] = bool(host.wait_for(all_hold, 60.0, 0.25))
        record["deploy_wall_s"] = time.monotonic() - t_plan
        time.sleep(2.0 / SPEEDUP * 2)  # 2 s of simulated time standing still
        record["last_pose"] = {n: host.seen("TSC_POSE", n)[-1][1] for n in FLEET}
        record["elapsed_wall_s"] = time.monotonic() - t_start
    finally:
        for p in robots.values():
            p.send_signal(signal.SIGINT)
        record["robot_exit"] = {}
        for node, p in robots.items():
            try:
                _, err = p.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                _, err = p.communicate()
            record["robot_exit"][node] = (p.returncode, err)
        host.close()
        bus.shutdown()
        time.sleep(0.2)
        dump.send_signal(signal.SIGINT)
        dump.wait(5)
    return record


def test_every_robot_announces_itself_in_boot(run):
    for node, hb in run["first_heartbeat"].items():
        assert hb["State"] == 0, f"robot {node} first heartbeat in state {hb['State']}"
        assert hb["FwMajor"] >= 1
        assert hb["Insecure"] == 1  # started --insecure: it says so on the bus


def test_configuration_is_acknowledged_and_bad_values_refused(run):
    assert run["bad_config"] is not None, "no answer to the refused configuration"
    assert run["bad_config"]["Result"] == 10  # NO_TURN_AUTHORITY
    assert run["bad_config"]["BadSignal"] == 2  # Speed_m_s
    for node, ack in run["config_acks"].items():
        assert ack is not None and ack["Result"] == 0, f"robot {node}: {ack}"
    for node, (_, speed, _, _) in FLEET.items():
        last = run["host"].seen("TSC_ROBOT_HEARTBEAT", node)[-1][1]
        assert abs(last["Speed_m_s"] - speed) < 1e-3


def test_waypoints_are_acknowledged(run):
    for node, acks in run["acks"].items():
        assert [(a["Seq"], a["Result"]) for a in acks[:2]] == [(0, 0), (1, 0)], f"robot {node}: {acks}"


def test_every_robot_stops_at_its_final_waypoint(run):
    assert run["all_hold"], "not every robot reported HOLD at its final waypoint"
    for node, (_, _, _, final) in FLEET.items():
        rows = read_traj(run["traj"][node])
        end = rows[-1]
        miss = math.hypot(end["x"] - final[0], end["y"] - final[1])
        assert miss <= ARRIVAL_M + 0.01, f"robot {node} stopped {miss:.3f} m from its target"
        hold = [r for r in rows if r["state"] == "HOLD"]
        settled = [r for r in hold if r["t"] >= hold[0]["t"] + 1.0]  # the base brakes at 0.3 m/s^2
        assert len(settled) > 10
        drift = math.hypot(settled[-1]["x"] - settled[0]["x"], settled[-1]["y"] - settled[0]["y"])
        assert drift < 0.001, f"robot {node} moved {drift:.4f} m while holding"
        pose = run["last_pose"][node]  # what it reported over CAN (odometry)
        assert math.hypot(pose["X_m"] - end["x"], pose["Y_m"] - end["y"]) < 0.05


def test_intermediate_waypoint_is_passed_through(run):
    for node, (_, _, mid, _) in FLEET.items():
        rows = read_traj(run["traj"][node])
        closest = min(math.hypot(r["x"] - mid[0], r["y"] - mid[1]) for r in rows)
        # within the arrival radius, give or take one trajectory sample of travel
        assert closest <= ARRIVAL_M + 0.05 * 0.5, f"robot {node} passed {closest:.3f} m from its waypoint"
        tracking = [r for r in rows if r["state"] == "TRACKING"]
        held_between = any(r["state"] == "HOLD" for r in rows if tracking[0]["t"] < r["t"] < tracking[-1]["t"])
        assert not held_between, f"robot {node} stopped at its intermediate waypoint"


def test_tracks_at_constant_speed(run):
    for node, (_, speed, _, _) in FLEET.items():
        rows = [r for r in read_traj(run["traj"][node]) if r["state"] == "TRACKING"]
        t_first = rows[0]["t"]
        steady = [r for r in rows if r["t"] > t_first + 2.0]  # after the Kobuki's 0.3 m/s^2 ramp
        speeds = [math.hypot(b["x"] - a["x"], b["y"] - a["y"]) / (b["t"] - a["t"])
                  for a, b in zip(steady, steady[1:]) if b["t"] > a["t"]]
        speeds.sort()
        # It cruises at its set speed and never faster. Not the median: the turn at the
        # intermediate waypoint, the final leg's braking and, now and then, the safety filter
        # slowing for a parked peer (robot 3 swings towards robot 1's stop) take up to half
        # of a path this short.
        cruise = speeds[int(0.9 * (len(speeds) - 1))]
        assert abs(cruise - speed) <= 0.02 * speed, f"robot {node}: 90th percentile {cruise:.3f} m/s, set {speed}"
        # (5 %: a 50 ms sample's time is written to the millisecond)
        assert speeds[-1] <= 1.05 * speed, f"robot {node}: {speeds[-1]:.3f} m/s, faster than its set {speed}"


def test_every_pair_keeps_its_separation(run):
    """Every robot has the default footprint (separation.DEFAULT_RADIUS_M, a Kobuki's) and
    avoidance on: no centre distance below r_i + r_j + 0.025 m, from the true poses
    (the robots' files, on their shared wall_s clock) and from the TSC_POSE frames the
    host heard (its receive times)."""
    assert_separated(separation.read_robot_trajs(run["traj"]), "true poses")
    assert_separated({n: separation.Track.of([(t, v["X_m"], v["Y_m"]) for t, v in run["host"].seen("TSC_POSE", n)])
                      for n in FLEET}, "TSC_POSE")


def test_robots_exit_cleanly_on_sigint(run):
    for node, (rc, err) in run["robot_exit"].items():
        assert rc == 0, f"robot {node} exited {rc}: {err}"


def test_capture_decodes_with_zero_unknown_frames(run):
    frames, bad = read_bus_log(run["dump"])
    assert len(frames) + len(bad) > 200
    counts = {}
    for _, name, _, _ in frames:
        counts[name] = counts.get(name, 0) + 1
    assert not bad, bad[:5]
    for name in ("TSC_ROBOT_HEARTBEAT", "TSC_HOST_HEARTBEAT", "TSC_CONFIG", "TSC_ACK", "TSC_WAYPOINT",
                 "TSC_WAYPOINT_ACK", "TSC_POSE", "TSC_STATUS", "TSC_DIAG"):
        assert counts.get(name, 0) > 0, f"no {name} in the capture"
    assert not run["host"].refused, run["host"].refused[:5]
