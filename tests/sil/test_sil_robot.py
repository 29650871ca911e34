"""One SIL robot on a real vcan bus: the pty base link, its command line, its clear errors."""
import csv
import math
import signal
import subprocess
import time

import can

from tsc_tools import proto
from test_sil_fleet import CHANNEL, OUT, ROBOT

SPEEDUP = 4.0


def start(node, *extra, traj=None):
    args = [str(ROBOT), "--can", CHANNEL, "--node", str(node), "--speedup", str(SPEEDUP), "--quiet", "--insecure", *extra]
    if traj:
        args += ["--traj", str(traj)]
    return subprocess.Popen(args, stderr=subprocess.PIPE, text=True)


def wait_frame(bus, name, node, timeout_s, where=lambda v: True):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = bus.recv(0.1)
        if msg is None:
            continue
        got, nd = proto.find(msg.arbitration_id, msg.is_extended_id)
        if got is not None and got.name == name and nd == node:
            _, _, values = proto.decode(msg.arbitration_id, msg.data)
            if where(values):
                return values
    return None


def send(bus, name, values, node=0):
    fid, data = proto.encode(name, values, node)
    bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))


def stop(p):
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=10)
    return p.returncode, err


def test_pty_base_link_drives_to_a_waypoint():
    OUT.mkdir(parents=True, exist_ok=True)
    traj = OUT / "robot-pty.csv"
    bus = can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True)
    try:
        hb_id, hb_data = proto.encode("TSC_HOST_HEARTBEAT", dict(PlanEpoch=1, Counter=0, HostState=2, GoneNode=0, Insecure=0))
        period = proto.message("TSC_HOST_HEARTBEAT").cycle_time / 1000.0 / SPEEDUP
        beat = bus.send_periodic(can.Message(arbitration_id=hb_id, data=hb_data, is_extended_id=False), period)
        robot = start(21, "--base", "pty", "--pose", "0,0,0", traj=traj)
        assert wait_frame(bus, "TSC_ROBOT_HEARTBEAT", 21, 10.0, lambda v: v["State"] == 1), \
            "the robot on a pty base never became IDLE (no base feedback through the pty?)"
        send(bus, "TSC_WAYPOINT", dict(PlanEpoch=1, Seq=0, Final=1, X_m=1.0, Y_m=0.5), 21)
        held = wait_frame(bus, "TSC_STATUS", 21, 30.0, lambda v: v["State"] == 3)
        beat.stop()
        rc, err = stop(robot)
    finally:
        bus.shutdown()
    assert held is not None, "never reached HOLD"
    assert rc == 0, err
    rows = list(csv.DictReader(open(traj)))
    assert list(rows[0].keys()) == ["t", "x", "y", "theta", "state", "alpha", "rho", "omega"]
    end = rows[-1]
    assert math.hypot(float(end["x"]) - 1.0, float(end["y"]) - 0.5) < 0.04


def test_missing_interface_is_a_clear_error():
    p = subprocess.run([str(ROBOT), "--can", "vcan9", "--node", "2", "--insecure"], capture_output=True, text=True, timeout=10)
    assert p.returncode == 1
    assert "vcan9" in p.stderr and "No such device" in p.stderr


def test_bad_options_are_clear_errors():
    cases = [
        (["--can", CHANNEL, "--node", "0"], "--node"),
        (["--can", CHANNEL, "--node", "2", "--speed", "fast"], "--speed"),
        (["--can", CHANNEL, "--node", "2", "--profile", "tank"], "--profile"),
        (["--can", CHANNEL, "--node", "2", "--bogus"], "--bogus"),
        (["--node", "2"], "--can"),
        (["--can", CHANNEL, "--node", "2", "--speed", "0.65"], "NO_TURN_AUTHORITY"),
        (["--can", CHANNEL, "--node", "2", "--base", "/dev/nonexistent-tty"], "/dev/nonexistent-tty"),
    ]
    for args, needle in cases:
        p = subprocess.run([str(ROBOT), *args, "--insecure"], capture_output=True, text=True, timeout=10)
        assert p.returncode != 0, args
        assert needle in p.stderr, (args, p.stderr)


def test_busy_node_id_is_refused():
    first = start(22)
    try:
        time.sleep(2.0 / SPEEDUP)  # let it announce itself
        second = subprocess.run([str(ROBOT), "--can", CHANNEL, "--node", "22", "--speedup", str(SPEEDUP), "--insecure"],
                                capture_output=True, text=True, timeout=20)
    finally:
        rc, err = stop(first)
    assert second.returncode == 1
    assert "node id 22 is busy" in second.stderr
    assert rc == 0, err
