"""The peer-avoidance scenario kit: robots sent straight at each other by a scripted host with
no dispatcher, their broadcast poses recorded on every bus, the closest approach on one clock,
and the checks (separation, arrival, time against driving alone). Used by
tests/sil/test_sil_safety.py and, with the robots behind tsc-can-bridge, by
tests/fault/test_fault_peers.py.
"""
import bisect
import math
import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import can

from tsc_tools import proto
from silhost import EPOCH, SPEEDUP, Host, read_traj

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "build" / "firmware" / "tsc-robot-sil"
OUT = Path(os.environ.get("TSC_SIL_OUT", ROOT / "out" / "test-sil"))
HOST_BUS = os.environ.get("TSC_CAN", "vcan0")
RADIUS_M = 0.177           # the Kobuki footprint, the robots' default
CLEARANCE_M = 0.025        # half the default 0.05 m margin
ARRIVAL_M = 0.02 + 0.01    # the node's arrival radius, and one trajectory sample of slack
HOLD = 3                   # TSC_WIRE_STATE_HOLD


@dataclass
class Robot:
    node: int
    pose: Tuple[float, float, float]
    target: Tuple[float, float]
    speed_m_s: float = 0.2
    bus: str = HOST_BUS


@dataclass
class Result:
    closest_m: float
    closest_pair: Tuple[int, int]
    closest_t_s: float          # simulated time from the waypoints
    all_hold: bool
    deploy_s: float             # simulated: the longest time from tracking to holding (trajectories)
    end: Dict[int, Tuple[float, float]] = field(default_factory=dict)  # true final positions
    tracks: Dict[int, List[Tuple[float, float, float]]] = field(default_factory=dict)  # (t, x, y) poses
    exits: Dict[int, Tuple[int, str]] = field(default_factory=dict)
    last_status: Dict[int, Optional[dict]] = field(default_factory=dict)  # as the host last heard it


class PoseRecorder:
    """Every TSC_POSE on one bus, stamped by the kernel (one clock for every bus)."""

    def __init__(self, channel: str):
        self.base = proto.message("TSC_POSE").frame_id
        self.bus = can.Bus(interface="socketcan", channel=channel, ignore_config=True,
                           can_filters=[{"can_id": self.base, "can_mask": 0x780}])
        self.tracks: Dict[int, List[Tuple[float, float, float]]] = {}
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            msg = self.bus.recv(0.05)
            # the kernel filter is set after the socket is bound: a frame of another
            # message can slip in before it
            if msg is None or msg.is_error_frame or msg.arbitration_id & 0x780 != self.base:
                continue
            name, node, v = proto.decode(msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_remote_frame)
            if name == "TSC_POSE":
                self.tracks.setdefault(node, []).append((msg.timestamp, v["X_m"], v["Y_m"]))

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2.0)
        self.bus.shutdown()


def _at(track: List[Tuple[float, float, float]], t: float) -> Tuple[float, float]:
    """The track's position at time t, linear between samples, held outside them."""
    i = bisect.bisect_left(track, (t, -math.inf, -math.inf))
    if i == 0:
        return track[0][1], track[0][2]
    if i == len(track):
        return track[-1][1], track[-1][2]
    (t0, x0, y0), (t1, x1, y1) = track[i - 1], track[i]
    f = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
    return x0 + f * (x1 - x0), y0 + f * (y1 - y0)


def closest_approach(tracks: Dict[int, List[Tuple[float, float, float]]], step_s: float
                     ) -> Tuple[float, Tuple[int, int], float]:
    """The smallest centre distance of any two tracks, on a common time grid."""
    best = (math.inf, (0, 0), 0.0)
    nodes = sorted(tracks)
    t0 = max(tracks[n][0][0] for n in nodes)
    t1 = min(tracks[n][-1][0] for n in nodes)
    t = t0
    while t <= t1:
        for i, a in enumerate(nodes):
            for b in nodes[i + 1:]:
                (xa, ya), (xb, yb) = _at(tracks[a], t), _at(tracks[b], t)
                d = math.hypot(xa - xb, ya - yb)
                if d < best[0]:
                    best = (d, (a, b), t)
        t += step_s
    return best


def run_scenario(tag: str, robots: List[Robot], host_bus: str = HOST_BUS, timeout_s: float = 120.0) -> Result:
    """Starts the robots (each on its bus), sends each its target once, waits until all hold
    (or timeout_s of wall time), and measures."""
    assert ROBOT.exists(), f"{ROBOT} is missing: run 'make all'"
    OUT.mkdir(parents=True, exist_ok=True)
    buses = sorted({r.bus for r in robots} | {host_bus})
    recorders = {b: PoseRecorder(b) for b in buses}
    bus = can.Bus(interface="socketcan", channel=host_bus, ignore_config=True)
    host = Host(bus)
    procs: Dict[int, subprocess.Popen] = {}
    traj = {r.node: OUT / f"{tag}-robot{r.node}.csv" for r in robots}
    try:
        for r in robots:
            procs[r.node] = subprocess.Popen(
                [str(ROBOT), "--can", r.bus, "--node", str(r.node), "--pose", "%g,%g,%g" % r.pose,
                 "--speed", str(r.speed_m_s), "--speedup", str(SPEEDUP), "--traj", str(traj[r.node]),
                 "--traj-period", "0.05", "--quiet", "--insecure"], stderr=subprocess.PIPE, text=True)
        nodes = [r.node for r in robots]
        up = host.wait_for(lambda: all(any(v["State"] == 1 for _, v in host.seen("TSC_ROBOT_HEARTBEAT", n))
                                       for n in nodes), 10.0)
        assert up, f"{tag}: not every robot came up IDLE: " + "; ".join(
            f"robot {n}: {'exited ' + str(p.poll()) if p.poll() is not None else 'running'}" for n, p in procs.items())
        time.sleep(1.0 / SPEEDUP)  # a few poses each: every robot knows where the others are
        for r in robots:
            host.send("TSC_WAYPOINT", dict(PlanEpoch=EPOCH, Seq=0, Final=1, X_m=r.target[0], Y_m=r.target[1]),
                      r.node)

        t_sent = time.monotonic()

        def all_hold() -> bool:  # each robot's latest status, since the waypoints
            last = {n: host.seen("TSC_STATUS", n, t_sent) for n in nodes}
            return all(s and s[-1][1]["State"] == HOLD and s[-1][1]["Final"] == 1 for s in last.values())
        held = bool(host.wait_for(all_hold, timeout_s, 0.1))
        last_status = {n: (host.seen("TSC_STATUS", n, t_sent) or [(0.0, None)])[-1][1] for n in nodes}
        time.sleep(1.0 / SPEEDUP)
    finally:
        for p in procs.values():
            p.send_signal(signal.SIGINT)
        exits = {}
        for node, p in procs.items():
            try:
                _, err = p.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                _, err = p.communicate()
            exits[node] = (p.returncode, err)
        host.close()
        bus.shutdown()
        for rec in recorders.values():
            rec.close()
    tracks: Dict[int, List[Tuple[float, float, float]]] = {}
    for r in robots:  # each robot's poses as heard on its own bus: none lost on the way
        tracks[r.node] = sorted(recorders[r.bus].tracks.get(r.node, []))
        assert len(tracks[r.node]) > 20, f"{tag}: robot {r.node}: {len(tracks[r.node])} poses recorded"
    step_s = 0.02 / SPEEDUP
    d, pair, t = closest_approach(tracks, step_s)
    result = Result(closest_m=d, closest_pair=pair, closest_t_s=(t - tracks[pair[0]][0][0]) * SPEEDUP,
                    all_hold=held, deploy_s=0.0, exits=exits, tracks=tracks,
                    last_status=last_status)
    for r in robots:
        rows = read_traj(traj[r.node])
        result.end[r.node] = (rows[-1]["x"], rows[-1]["y"])
        # the robot's own simulated clock: a loaded machine slows the robots, not this figure
        start = next((x["t"] for x in rows if x["state"] == "TRACKING"), None)
        hold = next((x["t"] for x in rows if start is not None and x["t"] > start and x["state"] == "HOLD"), None)
        result.deploy_s = max(result.deploy_s, hold - start if hold is not None else math.inf)
    print(f"test_sil_safety: {tag}: closest {d:.3f} m (robots {pair[0]} and {pair[1]}), "
          f"{'all hold' if held else 'NOT all holding'}, the last after {result.deploy_s:.1f} s simulated")
    return result


def check(result: Result, robots: List[Robot], alone_s: float, max_ratio: float) -> None:
    """The scenario's assertions: separation, arrival, time, clean exit."""
    need = 2 * RADIUS_M + CLEARANCE_M
    assert result.closest_m >= need, \
        f"robots {result.closest_pair} came within {result.closest_m:.3f} m (need {need:.3f})"
    assert result.all_hold, f"not every robot reported HOLD at its target: {result.last_status}"
    for r in robots:
        x, y = result.end[r.node]
        miss = math.hypot(x - r.target[0], y - r.target[1])
        assert miss <= ARRIVAL_M, f"robot {r.node} stopped {miss:.3f} m from its target"
    assert result.deploy_s <= max_ratio * alone_s, \
        f"{result.deploy_s:.1f} s simulated, more than {max_ratio} x {alone_s:.1f} s alone"
    for node, (rc, err) in result.exits.items():
        assert rc == 0, f"robot {node} exited {rc}: {err}"


# Two scenes at once, 20 m apart (far beyond the filter's reach): a head-on pair on y = 0,
# a right-angle crossing around (20, 0) that brings both to its centre together.
ALONE_S = 3.0 / 0.2 + 2.0  # 3 m at 0.2 m/s, plus the Kobuki's ramps and the last approach
