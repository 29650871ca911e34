"""Helpers of the fault scenarios: the bridge process, a fleet behind it, bus captures.

The robots and the dispatcher are started with the helpers of tests/sil/dispatchkit.py
(imported, not copied): its Fleet on the robot-side bus, its Dispatch on the host-side bus,
each with the plain or the sanitized binaries. Everything runs inside tools/vcan-run --buses 2.
"""
import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
OUT = Path(os.environ.get("TSC_FAULT_OUT", ROOT / "out" / "test-fault"))
# dispatchkit writes its robots' trajectories under TSC_DISPATCH_OUT: keep them with ours.
os.environ.setdefault("TSC_DISPATCH_OUT", str(OUT))
import dispatchkit as td  # noqa: E402  (tests/sil is on pytest's pythonpath: tests/pytest.ini)
from silhost import wait_for  # noqa: E402

HOST_BUS, ROBOT_BUS = "vcan0", "vcan1"
BRIDGE = BUILD / "tests" / "tsc-can-bridge"
SAN_BRIDGE = BUILD / "san" / "tests" / "tsc-can-bridge"
SAN_ROBOT = BUILD / "san" / "firmware" / "tsc-robot-sil"
SAN_DISPATCH = BUILD / "san" / "host" / "tsc-dispatch"
SCENARIO = "fig4-small"  # 4 robots, 60 clients (tests/demo/scenarios)
CLIENTS = td.SCEN / f"{SCENARIO}-clients.csv"
ROBOTS = td.SCEN / f"{SCENARIO}-robots.csv"
DEPLOY_ARGS = ["--clients", str(CLIENTS), "--robots-file", str(ROBOTS), "--robots", "4", "--mode", "direct",
               "--method", "global"]
# Half of 500 kbit/s in 8-byte frames with worst-case stuffing (135 bits): 1852 frames/s.
HALF_BUS_FRAMES_S = 1850
ROBOT_STARTUP_S = 1.0  # wall: past tsc-robot-sil's node-id check (2 heartbeat periods, 0.25 s at speed-up 4)
SANITIZER_ERRORS = re.compile(r"ERROR: AddressSanitizer|ERROR: LeakSanitizer|runtime error:")


@contextlib.contextmanager
def _td_globals(**values):
    """dispatchkit reads its bus and binaries from module globals when a Fleet or a Dispatch
    starts: set them for that moment."""
    old = {k: getattr(td, k) for k in values}
    for k, v in values.items():
        setattr(td, k, v)
    try:
        yield
    finally:
        for k, v in old.items():
            setattr(td, k, v)


# Other binaries can be put to the test (e.g. a planted bug, to see a scenario fail).
td.ROBOT = Path(os.environ.get("TSC_FAULT_ROBOT", td.ROBOT))
td.DISPATCH = Path(os.environ.get("TSC_FAULT_DISPATCH", td.DISPATCH))


def start_fleet(tag, robot=td.ROBOT, key=td.KEY):
    """The scenario's four SIL robots on the robot-side bus (key None: --insecure)."""
    with _td_globals(CHANNEL=ROBOT_BUS, ROBOT=robot):
        return td.Fleet(SCENARIO, tag, key)


def start_dispatch(args, log_dir=None, dispatch=td.DISPATCH, stdin=subprocess.DEVNULL, key=td.KEY):
    """tsc-dispatch on the host-side bus, with dispatchkit's common options (key None: --insecure)."""
    with _td_globals(CHANNEL=HOST_BUS, DISPATCH=dispatch):
        return td.Dispatch(args, log_dir, stdin=stdin, key=key)


def reboot_robot(fleet, node):
    """Kills robot `node` and starts it again with the same command line (same node id, start
    pose and speed: a power cycle), its trajectory going to robotN-reboot.csv."""
    old = fleet.procs[node]
    old.kill()
    old.wait(10)
    args = [a.replace(f"robot{node}.csv", f"robot{node}-reboot.csv") for a in old.args]
    fleet.procs[node] = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)
    return old


ROBOT_EXIT = re.compile(r"node (\d+) stopped at t=([\d.]+) s in (\w+); rx (\d+) tx (\d+) frames, (\d+) refused, "
                        r"(\d+) tx dropped, (\d+) loop overruns")


def robot_exit_summary(stderr):
    """The exit line of tsc-robot-sil as a dict (None if it did not print one)."""
    m = ROBOT_EXIT.search(stderr or "")
    if not m:
        return None
    keys = ("node", "t_s", "state", "rx", "tx", "refused", "tx_dropped", "loop_overruns")
    return {k: (v if k == "state" else float(v) if k == "t_s" else int(v)) for k, v in zip(keys, m.groups())}


class Bridge:
    """A tsc-can-bridge process between the two buses; stop() returns its JSON summary.

    One at a time: two bridges between the same buses pass each other's frames round for
    ever (every frame comes back, its copies multiply, the buses fill with old frames), so a
    new one first kills any earlier one still running (left by a test that failed before
    stopping it)."""

    running: "list[Bridge]" = []

    def __init__(self, tag, args, binary=BRIDGE):
        for old in list(Bridge.running):
            print(f"faultlib: killing the bridge '{old.tag}' still running before starting '{tag}'")
            old.kill()
        self.tag = tag
        self.json = OUT / f"{tag}-bridge.json"
        if self.json.exists():
            self.json.unlink()
        cmd = [str(binary), "--host", HOST_BUS, "--robot", ROBOT_BUS, "--summary-json", str(self.json)] + args
        self.p = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
        Bridge.running.append(self)
        self.stderr_lines = []
        self.up = threading.Event()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        if not self.up.wait(20):
            self.kill()
            raise AssertionError("bridge did not come up: " + "".join(self.stderr_lines))

    def _read(self):
        for line in self.p.stderr:
            self.stderr_lines.append(line)
            if ": up: " in line:
                self.up.set()

    def stop(self):
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
        try:
            rc = self.p.wait(20)
        finally:
            self.kill()
        self.reader.join(5)
        assert rc == 0, "".join(self.stderr_lines)
        with open(self.json) as f:
            return json.load(f)

    def kill(self):
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait(10)
        if self in Bridge.running:
            Bridge.running.remove(self)


SENTINEL = "7FF#5453432D454E4421"  # "TSC-END!" on an id of no message: marks the end of a capture


class Capture:
    """candump -L of one bus, with kernel filters (can-utils syntax ID:MASK), into the guest's
    tmpfs while it runs and into `path` when stopped. candump lags behind on a busy guest and
    drops its backlog when interrupted, so stop() first puts a sentinel frame on the bus and
    waits until candump has written it: every frame before the stop is in the capture."""

    def __init__(self, path, bus, filters=()):
        self.path, self.bus = Path(path), bus
        self.tmp = Path(tempfile.mkdtemp()) / self.path.name
        spec = bus + ("," + ",".join(tuple(filters) + (SENTINEL.split("#")[0] + ":7FF",)) if filters else "")
        self.f = open(self.tmp, "w")
        self.err_path = self.path.with_suffix(".stderr")
        self.err = open(self.err_path, "w")
        self.p = subprocess.Popen(["stdbuf", "-oL", "candump", "-L", "-r", str(4 << 20), spec], stdout=self.f,
                                  stderr=self.err)
        time.sleep(0.2)

    def _caught_up(self, timeout_s):
        subprocess.run(["cansend", self.bus, SENTINEL], check=True)
        return wait_for(lambda: SENTINEL in self.tmp.read_text(), timeout_s)

    def stop(self):
        """The frames (and the refused ones) as td.read_bus_log reads them; fails if candump
        ended by itself or never caught up (its capture would be cut short)."""
        running = self.p.poll() is None
        caught_up = running and self._caught_up(20)
        if self.p.poll() is None:
            self.p.send_signal(signal.SIGINT)
        try:
            self.p.wait(10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
        self.f.close()
        self.err.close()
        lines = [x for x in self.tmp.read_text().splitlines(keepends=True) if SENTINEL not in x]
        self.path.write_text("".join(lines))
        # td.read_bus_log reads data frames; remote frames (junk only) are refused here
        remote = [x for x in lines if "#R" in x]
        self.tmp.write_text("".join(x for x in lines if "#R" not in x))
        frames, refused = td.read_bus_log(self.tmp)
        shutil.rmtree(self.tmp.parent, ignore_errors=True)
        assert running, f"candump ended early ({self.p.returncode}): {self.err_path.read_text()}"
        assert caught_up, "candump did not catch up with the bus within 20 s"
        return frames, refused + [(x.strip(), "remote frame") for x in remote]


def stop_all(*things):
    """Stops whatever was started, in order, ignoring the ones already gone."""
    for t in things:
        if t is None:
            continue
        if isinstance(t, td.Dispatch):
            if t.p.poll() is None:
                t.p.kill()
                t.wait(10)
        elif isinstance(t, Bridge):
            t.kill()
        elif isinstance(t, Capture):
            if t.p.poll() is None:
                t.p.kill()
                t.p.wait()
        else:
            t.stop()


TELEMETRY_FILTERS = ("400:780", "480:780")  # TSC_POSE and TSC_DIAG of every node


def deploy(tag, bridge_args, extra_args=(), robot=td.ROBOT, dispatch=td.DISPATCH, bridge=BRIDGE):
    """One direct-mode deployment of the scenario through a bridge with bridge_args, with the
    robots' TSC_POSE and TSC_DIAG captured on the host bus (where only real robot frames
    arrive: the bridge does not forward the junk it puts on the robot side)."""
    b = fleet = d = capture = None
    try:
        capture = Capture(OUT / f"{tag}-telemetry.log", HOST_BUS, TELEMETRY_FILTERS)
        fleet = start_fleet(tag, robot)
        # The bridge (and its junk) only after the robots' start-up check: that check takes any
        # frame on its own heartbeat id for another robot with the same node id.
        time.sleep(ROBOT_STARTUP_S)
        b = Bridge(tag, bridge_args, bridge)
        d = start_dispatch(DEPLOY_ARGS + ["--until-deployed", "--timeout", "150"] + list(extra_args), OUT / tag,
                           dispatch)
        rc = d.wait(150)
    except BaseException:
        stop_all(b)
        raise
    finally:
        stop_all(d, fleet)
        if b is None:
            stop_all(capture)
        telemetry = capture.stop() if capture else ([], [])
    summary_path = OUT / tag / "summary.json"
    bridge_summary = b.stop()
    return dict(rc=rc, err=d.stderr(), summary=td.load_summary(OUT / tag) if summary_path.exists() else None,
                fleet=fleet, bridge=bridge_summary, bridge_stderr="".join(b.stderr_lines), telemetry=telemetry[0],
                telemetry_refused=telemetry[1],
                robots={n: robot_exit_summary(err) for n, (_, err) in fleet.exits.items()})


FLEET_IDS = {r["id"] for r in td.read_robots(SCENARIO)}


def final_H(summary):
    """H at the final poses of the fleet's robots, recomputed here from summary.json (td.H_of,
    independent of the C code). Junk on the host bus can add phantom entries to the summary's
    robot list (frames of other node ids that decode); they are not robots of the fleet."""
    robots = sorted((r for r in summary["robots"] if r["id"] in FLEET_IDS), key=lambda r: r["id"])
    clients = [tuple(c) for c in summary["clients"]]
    return td.H_of(clients, [r["final"][:2] for r in robots], [r["speed"] for r in robots])


def crashes(fleet=None, dispatchers=()):
    """Processes that did not end through their own exit path: a robot without its exit line or
    with a non-zero status, a dispatcher ended by a signal (status < 0 or >= 128). Processes the
    test killed on purpose are not passed in."""
    out = []
    for node, (rc, err) in (fleet.exits.items() if fleet else ()):
        if rc != 0 or robot_exit_summary(err) is None:
            out.append(f"robot {node}: exit {rc}")
    for name, rc in dispatchers:
        if rc is None or rc < 0 or rc >= 128:
            out.append(f"{name}: exit {rc}")
    return out


def write_result(name, values):
    """The figures of a scenario, for RELIABILITY.md: out/test-fault/results/NAME.json."""
    d = OUT / "results"
    d.mkdir(parents=True, exist_ok=True)
    with open(d / f"{name}.json", "w") as f:
        json.dump(values, f, indent=1, sort_keys=True)
