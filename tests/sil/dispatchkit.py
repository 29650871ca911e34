"""The dispatcher test kit: SIL robots and tsc-dispatch on a vcan bus as processes, the scenario
files, H recomputed independently of the C code, the dispatcher's logs read back, and the
separation check of every run. Used by tests/sil/test_dispatch.py and, through
tests/fault/faultlib.py, by the fault scenarios (which point CHANNEL and ROBOT elsewhere).
"""
import csv
import json
import math
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

from tsc_tools import proto, separation

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
ROBOT = BUILD / "firmware" / "tsc-robot-sil"
DISPATCH = BUILD / "host" / "tsc-dispatch"
PLAN = BUILD / "host" / "tsc-plan"
SCEN = ROOT / "tests" / "demo" / "scenarios"
OUT = Path(os.environ.get("TSC_DISPATCH_OUT", ROOT / "out" / "test-dispatch"))
CHANNEL = os.environ.get("TSC_CAN", "vcan0")
# The throwaway fleet key of the vcan tests (make: build/test-fleet.key, git-ignored).
KEY = Path(os.environ.get("TSC_KEY_FILE", ROOT / "build" / "test-fleet.key"))
SPEEDUP = 4.0  # with 25 Hz loops: about 100 wake-ups/s per robot, what the QEMU guest keeps up with
LOOP_HZ = 25
# Simulated seconds. The guest pauses now and then when the machine is busy (other builds share
# its two cores); these keep such a pause (up to about 0.5 s wall) from tripping a robot's
# watchdog or losing a robot. A false loss would only cost a re-plan, which the tests tolerate.
WATCHDOG_S = 2.0
LOST_S = 3.0
TRAJ_PERIOD_S = 0.1  # the robots' trajectory files, simulated s
CLEARANCE_M = 0.025  # half the default 0.05 m margin: the least gap between two footprints
COMMON = ["--speedup", str(SPEEDUP), "--loop-hz", str(LOOP_HZ), "--profile", "unicycle",
          "--watchdog-ms", str(int(WATCHDOG_S * 1000)), "--lost-timeout", str(LOST_S), "--progress", "0"]
SUMMARY_KEYS = {"scenario", "mode", "method", "speedup", "clients", "assignment", "robots", "H",
                "deployment_time_s", "events"}
ROBOT_KEYS = {"id", "speed", "start", "final", "clients", "waypoints"}
WAYPOINT_KEYS = {"t", "epoch", "seq", "final", "x", "y"}


def key_args(key):
    """--key-file KEY, or --insecure for key None."""
    return ["--key-file", str(key)] if key is not None else ["--insecure"]


def read_robots(name):
    with open(SCEN / f"{name}-robots.csv") as f:
        return [dict(id=int(r["id"]), x=float(r["x"]), y=float(r["y"]), theta=float(r["theta"]),
                     speed=float(r["speed"])) for r in csv.DictReader(f)]


def read_clients(path):
    with open(path) as f:
        return [(float(r["x"]), float(r["y"]), float(r.get("w") or 1.0)) for r in csv.DictReader(f)]


def H_of(clients, poses, speeds):
    """H recomputed here, independently of the C code."""
    return sum(w * min(math.hypot(x - p[0], y - p[1]) / v for p, v in zip(poses, speeds)) for x, y, w in clients)


class Fleet:
    """SIL robots, one process each, started from a scenario's robots CSV."""

    def __init__(self, name, tag, key=KEY):
        """key: the fleet key file; None runs the robots --insecure."""
        self.dir = OUT / tag
        self.dir.mkdir(parents=True, exist_ok=True)
        self.robots = read_robots(name)
        self.procs = {}
        for r in self.robots:
            self.procs[r["id"]] = subprocess.Popen(
                [str(ROBOT), "--can", CHANNEL, "--node", str(r["id"]), *key_args(key),
                 "--pose", "%g,%g,%g" % (r["x"], r["y"], r["theta"]), "--speed", str(r["speed"]),
                 "--profile", "unicycle", "--omega-max", "3.14159", "--speedup", str(SPEEDUP),
                 "--loop-hz", str(LOOP_HZ), "--traj", str(self.dir / f"robot{r['id']}.csv"), "--traj-period", str(TRAJ_PERIOD_S)],
                stderr=subprocess.PIPE, text=True)
        self.exits = {}

    def kill(self, node):
        self.procs[node].kill()

    def stop(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for node, p in self.procs.items():
            try:
                _, err = p.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                _, err = p.communicate()
            self.exits[node] = (p.returncode, err)

    def traj(self, node):
        with open(self.dir / f"robot{node}.csv") as f:
            return [dict(t=float(r["t"]), x=float(r["x"]), y=float(r["y"]), state=r["state"],
                         wall_s=float(r["wall_s"])) for r in csv.DictReader(f)]

    def true_tracks(self, nodes=None):
        """The true poses of `nodes` (default all), from the robots' files on their wall_s clock."""
        nodes = nodes or [r["id"] for r in self.robots]
        return separation.read_robot_trajs({n: self.dir / f"robot{n}.csv" for n in nodes})


def assert_separated(tracks, source):
    """Every pair of tracks (robots with the default footprint) at least r_i + r_j + CLEARANCE_M
    apart at every moment both tracks cover. Returns the tightest pair."""
    pairs = separation.approaches(tracks)
    assert len(pairs) == len(tracks) * (len(tracks) - 1) // 2, f"{source}: tracks do not overlap in time"
    worst = min(pairs, key=lambda a: a.clearance_m)
    assert worst.clearance_m >= CLEARANCE_M, \
        f"{source}: robots {worst.pair} {worst.distance_m:.3f} m apart at t = {worst.t:.2f} (contact {worst.contact_m:.3f} m)"
    return worst


class Dispatch:
    """A tsc-dispatch process whose stderr (events) is read line by line as it runs."""

    def __init__(self, args, log_dir=None, stdin=subprocess.DEVNULL, key=KEY):
        cmd = [str(DISPATCH), "--can", CHANNEL, *key_args(key)] + COMMON + args
        if log_dir is not None:
            cmd += ["--log", str(log_dir)]
        self.p = subprocess.Popen(cmd, stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines = []
        self.cond = threading.Condition()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        self.out = ""

    def _read(self):
        for line in self.p.stderr:
            with self.cond:
                self.lines.append(line)
                self.cond.notify_all()

    def mark(self):
        with self.cond:
            return len(self.lines)

    def wait_line(self, text, timeout_s, since=0):
        """Index (+1) of the first line from `since` on that contains text, 0 on timeout."""
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while True:
                for i in range(since, len(self.lines)):
                    if text in self.lines[i]:
                        return i + 1
                left = deadline - time.monotonic()
                if left <= 0 or self.p.poll() is not None:
                    return 0
                self.cond.wait(left)

    def send(self, line):
        self.p.stdin.write(line + "\n")
        self.p.stdin.flush()

    def wait(self, timeout_s):
        try:
            self.out, _ = self.p.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.out, _ = self.p.communicate()
        self.reader.join(5)
        return self.p.returncode

    def stderr(self):
        return "".join(self.lines)


def load_summary(log_dir):
    with open(log_dir / "summary.json") as f:
        return json.load(f)


def tsc_plan_H(clients_csv, robots_csv, method):
    out = subprocess.run([str(PLAN), "--clients", str(clients_csv), "--robots", str(robots_csv), "--method", method],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)["H"]


def read_bus_log(path):
    """(wall time, name, node, values) of every frame of a candump -L file; refused frames too."""
    frames, refused = [], []
    for line in Path(path).read_text().splitlines():
        stamp, _, frame = line.split()
        fid, _, data = frame.partition("#")
        try:
            name, node, values = proto.decode(int(fid, 16), bytes.fromhex(data), len(fid) > 3)
        except proto.ProtoError as err:
            refused.append((line, str(err)))
            continue
        frames.append((float(stamp.strip("()")), name, node, values))
    return frames, refused


def all_reported(path, state, nodes):
    """Whether a candump -L file being written holds a TSC_STATUS in `state` from every node."""
    return reported(path, state) >= set(nodes)


def reported(path, state):
    """The nodes of which a candump -L file being written holds a TSC_STATUS in `state`."""
    seen = set()
    for line in Path(path).read_text().splitlines()[:-1]:  # the last line may be partial
        fid, _, data = line.split()[-1].partition("#")
        try:
            name, node, values = proto.decode(int(fid, 16), bytes.fromhex(data), len(fid) > 3)
        except (proto.ProtoError, ValueError):
            continue
        if name == "TSC_STATUS" and values["State"] == state:
            seen.add(node)
    return seen
