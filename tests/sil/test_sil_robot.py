"""One SIL robot on a real vcan bus: the pty base link, its command line, its clear errors, the
base's identity in the log and in TSC_DIAG, a silent base, the receive-drop counter."""
import csv
import math
import os
import re
import signal
import subprocess
import time

import can

from tsc_tools import proto
from silhost import CHANNEL, OUT, ROBOT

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
    assert list(rows[0].keys()) == ["t", "x", "y", "theta", "state", "alpha", "rho", "omega", "wall_s"]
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
        (["--can", CHANNEL, "--node", "2", "--base", "/dev/ttyUSB0", "--profile", "unicycle"],
         "--profile unicycle is the ideal simulated base"),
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


def diag_pages(bus, node, timeout_s):
    """TSC_DIAG pages (DiagPage -> values): the first CAN and LINK pages, the first BASE page that
    reads IDENTIFIED and the two BASE_ID pages after it."""
    pages = {}
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and len(pages) < 5:
        values = wait_frame(bus, "TSC_DIAG", node, max(0.0, deadline - time.monotonic()))
        if values is None:
            continue
        page = int(values["DiagPage"])
        if page == 2 and values["BaseInfo"] != 1:
            continue
        if page < 3 or 2 in pages:
            pages.setdefault(page, values)
    return pages


def unique_id(pages):
    parts = [int(pages[3 + k // 3][f"UniqueId{k}"]) for k in range(6)]
    return "-".join(f"{parts[2 * w + 1]:04X}{parts[2 * w]:04X}" for w in range(3))


def test_base_identity_in_the_log_and_on_the_bus():
    """The driver asks the (simulated) Kobuki for its versions and unique id at start, as
    kobuki_core does, logs them, and sends them in TSC_DIAG; at a 1 kHz loop over the pty link
    the base still gets 50 commands a second."""
    bus = can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True)
    try:
        robot = subprocess.Popen([str(ROBOT), "--can", CHANNEL, "--node", "26", "--speedup", str(SPEEDUP),
                                  "--base", "pty", "--loop-hz", "1000", "--insecure"], stderr=subprocess.PIPE, text=True)
        pages = diag_pages(bus, 26, 15.0)
        rc, err = stop(robot)
    finally:
        bus.shutdown()
    assert rc == 0, err
    assert set(pages) == {0, 1, 2, 3, 4}, f"DIAG pages heard: {sorted(pages)}"
    base = pages[2]
    assert [int(base[k]) for k in ("HwMajor", "HwMinor", "HwPatch", "FwMajor", "FwMinor", "FwPatch")] == \
        [1, 0, 4, 1, 2, 0]
    assert unique_id(pages) == "4B4F4255-4B490000-0000001A"  # the plant's id, node 26 in the last word
    assert "base: hardware 1.0.4, firmware 1.2.0, unique id 4B4F4255-4B490000-0000001A" in err, err
    rate = re.search(r"stopped at t=([\d.]+) s.*?(\d+) base commands", err)
    assert rate, err
    t_s, n = float(rate.group(1)), int(rate.group(2))
    periods = n - 1  # n commands span n - 1 periods of 20 ms
    # t is printed to 1 ms; compare period counts, not a rate that rounds across 50.0
    assert 0.9 * t_s / 0.020 <= periods <= (t_s + 0.0005) / 0.020, err


def test_silent_base_is_reported_not_waited_on():
    """A tty with nothing behind it (one end of a pty pair the test holds): the robot runs on,
    announces itself, reports the base SILENT after 2 s in the log and on the bus."""
    master, slave = os.openpty()
    path = os.ttyname(slave)
    bus = can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True)
    try:
        robot = subprocess.Popen([str(ROBOT), "--can", CHANNEL, "--node", "27", "--base", path, "--insecure"],
                                 stderr=subprocess.PIPE, text=True)
        assert wait_frame(bus, "TSC_ROBOT_HEARTBEAT", 27, 5.0) is not None, "no heartbeat: it waits on the base"
        silent = wait_frame(bus, "TSC_DIAG", 27, 8.0, lambda v: v["DiagPage"] == 2 and v["BaseInfo"] == 2)
        link = wait_frame(bus, "TSC_DIAG", 27, 3.0, lambda v: v["DiagPage"] == 1)
        rc, err = stop(robot)
        os.set_blocking(master, False)
        asked = os.read(master, 4096)  # what the driver wrote: base commands and the requests
    finally:
        bus.shutdown()
        os.close(master)
        os.close(slave)
    assert rc == 0, err
    assert silent is not None, "the base never read SILENT in TSC_DIAG"
    assert link is not None and link["BaseRxOverruns"] == 0 and link["BaseRxErrors"] == 0
    assert "base: no answer to the version request within 2 s (no feedback at all" in err, err
    assert b"\xAA\x55\x04\x09\x02\x0B\x00" in asked  # Request Extra: hardware, firmware, unique id


def test_receive_drops_are_counted():
    """A burst on an id the robot listens to overruns its socket's queue (the robot takes 16 frames
    a tick): the kernel's drop count (SO_RXQ_OVFL) comes out in TSC_DIAG page CAN and at exit."""
    bus = can.Bus(interface="socketcan", channel=CHANNEL, ignore_config=True)
    try:
        robot = start(28)
        assert wait_frame(bus, "TSC_ROBOT_HEARTBEAT", 28, 10.0) is not None
        # another robot's heartbeat id with this node's number: received, then ignored
        subprocess.run(["cangen", CHANNEL, "-I", "71C", "-L", "8", "-D", "i", "-g", "0", "-n", "30000"],
                       check=True, timeout=60)
        lost = wait_frame(bus, "TSC_DIAG", 28, 10.0, lambda v: v["DiagPage"] == 0 and v["CanRxOverruns"] > 0)
        robot.send_signal(signal.SIGINT)
        _, err = robot.communicate(timeout=10)
    finally:
        bus.shutdown()
    assert lost is not None, "no receive drops reported after a 30000-frame burst"
    exit_line = re.search(r"(\d+) frames lost on receive", err)
    assert exit_line is None or int(exit_line.group(1)) >= lost["CanRxOverruns"]
