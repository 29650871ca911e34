"""The host tools' command lines against a SIL robot on a real vcan bus (python-can socketcan),
all with the fleet key (--key-file): tsc-send commands it (and reads its answers), tsc-log
records and decodes the bus, tsc-monitor shows it; a recorded command sequence replayed as it
was (canplayer, or tsc-replay without a key) leaves a fresh robot idle, while tsc-replay
--key-file (the key holder re-sending the commands afresh) drives it."""
import csv
import io
import signal
import subprocess
import time
from pathlib import Path

from dispatchkit import KEY
from silhost import CHANNEL, OUT, ROBOT

BIN = Path(__file__).resolve().parents[2] / ".venv" / "bin"
BUS = ["-i", "socketcan", "-c", CHANNEL]
SBUS = BUS + ["--key-file", str(KEY)]
SPEEDUP = 4.0


def tool(name, *args, timeout=60):
    return subprocess.run([str(BIN / name), *args], capture_output=True, text=True, timeout=timeout)


def robot(node, *extra):
    return subprocess.Popen([str(ROBOT), "--can", CHANNEL, "--node", str(node), "--speedup", str(SPEEDUP),
                             "--key-file", str(KEY), "--quiet", *extra], stderr=subprocess.PIPE, text=True)


def stop(p):
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=10)
    assert p.returncode == 0, err


def decoded_rows(log_path, message=None):
    args = ["decode", str(log_path)] + (["--message", message] if message else [])
    out = tool("tsc-log", *args)
    assert out.returncode == 0, out.stderr
    return list(csv.DictReader(io.StringIO(out.stdout)))


def test_send_log_monitor_against_a_robot():
    OUT.mkdir(parents=True, exist_ok=True)
    blf = OUT / "tools-run.blf"
    rec = subprocess.Popen([str(BIN / "tsc-log"), "record", *BUS, str(blf)], stderr=subprocess.PIPE, text=True)
    bot = robot(31, "--pose", "0,0,0")
    try:
        time.sleep(1.0)
        # A refused configuration: the robot's answer names the reason; exit 1.
        bad = tool("tsc-send", "config", "motion", *SBUS, "--node", "31", "--speed-m-s", "0.65", "--profile", "KOBUKI",
                   "--omega-max-rad-s", "0", "--loop-rate-hz", "100", "--wait-ack", "5")
        assert bad.returncode == 1, bad.stdout + bad.stderr
        assert "NO_TURN_AUTHORITY" in bad.stdout + bad.stderr
        ok = tool("tsc-send", "config", "motion", *SBUS, "--node", "31", "--speed-m-s", "0.3", "--profile", "KOBUKI",
                  "--omega-max-rad-s", "0", "--loop-rate-hz", "100", "--wait-ack", "5")
        assert ok.returncode == 0, ok.stdout + ok.stderr
        wp = tool("tsc-send", "waypoint", *SBUS, "--node", "31", "--plan-epoch", "5", "--seq", "0", "--final",
                  "--x-m", "1.0", "--y-m", "0.4", "--wait-ack", "5")
        assert wp.returncode == 0 and "OK" in wp.stdout, wp.stdout + wp.stderr
        # A value the wire cannot carry never reaches the bus (exit 2).
        far = tool("tsc-send", "waypoint", *SBUS, "--node", "31", "--plan-epoch", "5", "--seq", "1",
                   "--x-m", "900", "--y-m", "0")
        assert far.returncode == 2 and "X_m" in far.stderr, far.stderr
        time.sleep(12.0 / SPEEDUP)  # ~1.1 m at 0.3 m/s, simulated
        mon = tool("tsc-monitor", *SBUS, "--duration", "2")
        assert mon.returncode == 0, mon.stderr
        assert "31" in mon.stdout and "HOLD" in mon.stdout, mon.stdout
        assert "authentication:" in mon.stdout and " 0 refused" in mon.stdout, mon.stdout
    finally:
        stop(bot)
        rec.send_signal(signal.SIGINT)
        rec.communicate(timeout=10)
    assert rec.returncode == 0
    rows = decoded_rows(blf)
    names = {r["message"] for r in rows}
    assert {"TSC_CONFIG", "TSC_ACK", "TSC_WAYPOINT", "TSC_WAYPOINT_ACK", "TSC_POSE", "TSC_STATUS"} <= names
    assert not [r for r in rows if r["error"]], "undecodable frames in the recording"
    poses = decoded_rows(blf, "TSC_POSE")
    last = poses[-1]
    assert abs(float(last["X_m"]) - 1.0) < 0.05 and abs(float(last["Y_m"]) - 0.4) < 0.05


def state_of(node, duration="3"):
    mon = tool("tsc-monitor", *SBUS, "--duration", duration)
    assert mon.returncode == 0, mon.stderr
    row = next((line.split() for line in mon.stdout.splitlines() if line.split()[:1] == [str(node)]), None)
    return row[1] if row else None


def test_replays_leave_a_fresh_robot_idle_and_the_key_holder_replays_afresh():
    OUT.mkdir(parents=True, exist_ok=True)
    commands = OUT / "commands.log"
    # Record a short authenticated command sequence (host frames only: no robot on the bus yet).
    rec = subprocess.Popen([str(BIN / "tsc-log"), "record", *BUS, str(commands)], stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    for seq, (x, final) in enumerate(((0.6, []), (1.2, ["--final"]))):
        sent = tool("tsc-send", "waypoint", *SBUS, "--node", "32", "--plan-epoch", "9", "--seq", str(seq),
                    *final, "--x-m", str(x), "--y-m", "0", "--handshake", "0.3")
        assert sent.returncode == 3, sent.stderr  # nobody to shake hands with: nothing sent
        time.sleep(0.2)
    bot = robot(33, "--pose", "0,0,0")
    try:
        time.sleep(1.5)
        for seq, (x, final) in enumerate(((0.6, []), (1.2, ["--final"]))):
            sent = tool("tsc-send", "waypoint", *SBUS, "--node", "33", "--plan-epoch", "9", "--seq", str(seq),
                        *final, "--x-m", str(x), "--y-m", "0", "--wait-ack", "3")
            assert sent.returncode == 0, sent.stdout + sent.stderr
    finally:
        stop(bot)
    rec.send_signal(signal.SIGINT)
    rec.communicate(timeout=10)
    # the recording addresses robot 33; the fresh robot is robot 33 again, restarted
    assert len(decoded_rows(commands, "TSC_WAYPOINT")) == 2
    bot = robot(33, "--pose", "0,0,0")
    try:
        time.sleep(1.5)  # booted and idle
        logged_as = commands.read_text().split()[1]  # the interface name the recorder wrote
        canplayer = subprocess.run(["canplayer", "-I", str(commands), f"{CHANNEL}={logged_as}"],
                                   capture_output=True, text=True, timeout=60)
        assert canplayer.returncode == 0, canplayer.stderr
        played = tool("tsc-replay", *BUS, "--fast", str(commands))
        assert played.returncode == 0, played.stderr
        assert state_of(33) == "IDLE"  # a recording, replayed as it was, is refused
        played = tool("tsc-replay", *SBUS, "--fast", str(commands))
        assert played.returncode == 0, played.stderr
        # 1.2 m at 0.2 m/s is 6 s simulated, 1.5 s wall: the final table shows it holding.
        assert state_of(33, "6") == "HOLD"
    finally:
        stop(bot)
