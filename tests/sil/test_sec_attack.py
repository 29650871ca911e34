"""The attack battery on a real vcan bus (tools/vcan-run: make test-sec, and make eval-sec
for the full count) against a SIL robot and the dispatcher, both holding the fleet key.

Against an idle robot: forged waypoints and configuration pages (random valid payloads,
random authenticators), the replay of an earlier run's frames (canplayer on its candump log,
same key) and of frames of this run (stale freshness), flipped bits in payload or MAC, a
missing or late authenticator, commands under another fleet key, and replays after the
robot restarted (before and after it re-synchronised). An attempt is obeyed when the robot
answers it (every command it acts on is answered), or leaves its pose, state or
configuration. Against the dispatcher: spoofed robot telemetry (poses of its robots, a robot
that does not exist) while it deploys. TSC_ATTACK_SCALE multiplies the attempt counts.
Every count is printed, and written to out/test-sec/attack.json.
"""
import csv
import json
import math
import os
import random
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import can
import pytest

from tsc_tools import proto, sec
from dispatchkit import DISPATCH, KEY, ROBOT, H_of, read_clients

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(os.environ.get("TSC_SEC_OUT", ROOT / "out" / "test-sec"))
CHANNEL = os.environ.get("TSC_CAN", "vcan0")
SCALE = float(os.environ.get("TSC_ATTACK_SCALE", "1"))
SPEEDUP = 4.0
NODE = 41
RESULTS = {}
HOST_HEARTBEAT_ID = proto.database().get_message_by_name("TSC_HOST_HEARTBEAT").frame_id


def n_of(base):
    return max(1, int(base * SCALE))


def socket_bus():
    return can.Bus(interface="socketcan", channel=CHANNEL)


def frame(name, values, node=0):
    fid, data = proto.encode(name, values, node)
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


def random_waypoint(rng):
    return frame("TSC_WAYPOINT", dict(PlanEpoch=rng.randrange(65536), Seq=rng.randrange(128), Final=rng.randrange(2),
                                      X_m=rng.uniform(-400, 400), Y_m=rng.uniform(-400, 400)), NODE)


def random_config(rng):
    page = rng.randrange(5)
    values = [dict(Page=0, Speed_m_s=rng.uniform(0.05, 0.5), Profile=rng.randrange(2),
                   OmegaMax_rad_s=rng.uniform(0.5, 5), LoopRate_Hz=rng.randrange(20, 200)),
              dict(Page=1, P=rng.uniform(0.6, 0.9), Q=rng.uniform(1.5, 5), K_1_s=rng.uniform(0, 5)),
              dict(Page=2, Eta=rng.uniform(0.1, 0.9), ArrivalRadius_m=rng.uniform(0.01, 0.1),
                   HeartbeatTimeout_ms=rng.randrange(500, 5000)),
              dict(Page=3, PosePeriod_ms=rng.randrange(50, 500), StatusPeriod_ms=rng.randrange(50, 500),
                   HeartbeatPeriod_ms=rng.randrange(50, 500)),
              dict(Page=4, Avoid=rng.randrange(2), Margin_m=rng.uniform(0, 0.5), MinSeparation_m=rng.uniform(0, 2))]
    return frame("TSC_CONFIG", values[page], NODE if rng.random() < 0.7 else 0)


def random_auth(rng, node=0):
    return can.Message(arbitration_id=sec.AUTH_ID + node, data=rng.randbytes(8), is_extended_id=False)


class Observer:
    """Verified frames of the robot, as the key holder sees them (its own socket)."""

    def __init__(self, keys):
        self.bus = sec.passive_bus(socket_bus(), keys)
        self.lock = threading.Lock()
        self.answers, self.last = [], {}
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self.stop.is_set():
            m = self.bus.recv(0.05)
            if m is None:
                continue
            try:
                name, node, values = proto.decode(m.arbitration_id, m.data)
            except proto.ProtoError:
                continue
            if node != NODE:
                continue
            with self.lock:
                # TSC_DIAG is paged, two pages in the same step: keep each signal's latest value
                self.last[name] = {**self.last.get(name, {}), **values} if name == "TSC_DIAG" else values
                if name in ("TSC_ACK", "TSC_WAYPOINT_ACK"):
                    self.answers.append((time.monotonic(), name, values))

    def answers_since(self, t):
        with self.lock:
            return [a for a in self.answers if a[0] >= t]

    def get(self, name):
        with self.lock:
            return dict(self.last.get(name, {}))

    def wait(self, name, pred, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            v = self.get(name)
            if v and pred(v):
                return v
            time.sleep(0.05)
        return None

    def close(self):
        self.stop.set()
        self.thread.join(2)
        self.bus.shutdown()


def start_robot(tag):
    OUT.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen([str(ROBOT), "--can", CHANNEL, "--node", str(NODE), "--pose", "0,0,0", "--speedup",
                             str(SPEEDUP), "--profile", "unicycle", "--key-file", str(KEY)],
                            stderr=open(OUT / f"robot-{tag}.log", "w"), text=True)


def stop_robot(p):
    p.send_signal(signal.SIGINT)
    p.wait(15)


def snapshot(obs):
    hb, pose = obs.get("TSC_ROBOT_HEARTBEAT"), obs.get("TSC_POSE")
    return dict(state=hb.get("State"), speed=hb.get("Speed_m_s"), epoch=hb.get("PlanEpoch"),
                x=pose.get("X_m"), y=pose.get("Y_m"))


def unchanged(a, b):
    return (a["state"], a["speed"], a["epoch"]) == (b["state"], b["speed"], b["epoch"]) and \
        abs(a["x"] - b["x"]) < 0.002 and abs(a["y"] - b["y"]) < 0.002


def record(part, attempts, obeyed):
    RESULTS[part] = dict(attempts=attempts, obeyed=obeyed)
    print(f"attack battery (vcan): {part:45s} {attempts:6d} attempts, {obeyed} obeyed")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "attack.json").write_text(json.dumps(RESULTS, indent=1))


def judge(obs, before, t0, settle=0.3):
    """Obeyed count of an attack that ran since t0: its answers, or a changed robot."""
    time.sleep(settle)
    answers = obs.answers_since(t0)
    return len(answers) + (0 if unchanged(before, snapshot(obs)) else 1)


def legit_host(keys):
    host = sec.SecureBus(socket_bus(), keys)
    assert host.handshake(NODE, 10.0), "no freshness handshake with the robot"
    return host


def send_and_wait(host, obs, msg, name, timeout=20.0, resend_s=2.0):
    """The first answer named name to msg, resent every resend_s as the dispatcher does: in the
    emulated guest the robot's 250 ms hold is 62 ms of wall time at speed-up 4, and a slow
    Python host's authenticator can miss it (the robot counts that as no authenticator)."""
    t0 = time.monotonic()
    end = t0 + timeout
    next_send = t0
    while time.monotonic() < end:
        if time.monotonic() >= next_send:
            host.send(msg)
            next_send = time.monotonic() + resend_s
        host.recv(0.05)  # keeps answering challenges
        got = [a for a in obs.answers_since(t0) if a[1] == name]
        if got:
            return got[0][2]
    return None


def host_still_obeyed(host, obs, epoch, x_m):
    """The real host's waypoint is still taken after an attack; then the host leaves."""
    ans = send_and_wait(host, obs, frame("TSC_WAYPOINT", dict(PlanEpoch=epoch, Seq=0, Final=1, X_m=x_m, Y_m=0.0), NODE),
                        "TSC_WAYPOINT_ACK")
    assert ans is not None and ans["Result"] == 0, ans
    host.shutdown()


@pytest.fixture(scope="module")
def keys():
    return sec.derive(sec.load_key(KEY), 0)


def test_attacks_on_an_idle_robot(keys):
    rng = random.Random(14)
    obs = Observer(keys)
    attacker = socket_bus()
    robot = start_robot("first")
    recorded = []  # (F, A) pairs of this run's legitimate host commands
    try:
        assert obs.wait("TSC_ROBOT_HEARTBEAT", lambda v: v["State"] == 1, 20), "robot not idle"
        host = legit_host(keys)
        # A legitimate run, recorded as it goes on the bus: a waypoint, a telemetry page, then a
        # stop and its release.
        log_lines = []
        send_raw = host.inner.send
        host.inner.send = lambda m, timeout=None: (log_lines.append(m), send_raw(m, timeout))[1]
        for m, name in ((frame("TSC_WAYPOINT", dict(PlanEpoch=5, Seq=0, Final=1, X_m=0.4, Y_m=0.0), NODE),
                         "TSC_WAYPOINT_ACK"),
                        (frame("TSC_CONFIG", dict(Page=3, PosePeriod_ms=100, StatusPeriod_ms=200,
                                                  HeartbeatPeriod_ms=500), NODE), "TSC_ACK")):
            ans = send_and_wait(host, obs, m, name)
            assert ans is not None and ans["Result"] == 0, ans
        assert obs.wait("TSC_STATUS", lambda v: v["State"] == 3, 60), "legitimate waypoint not reached"
        for _ in range(20):  # more of the run to replay: the same telemetry page, answered OK each time
            ans = send_and_wait(host, obs, frame("TSC_CONFIG", dict(Page=3, PosePeriod_ms=100, StatusPeriod_ms=200,
                                                                    HeartbeatPeriod_ms=500), NODE), "TSC_ACK")
            assert ans is not None and ans["Result"] == 0, ans
        host.send(frame("TSC_ESTOP", dict(Command=1, TargetNode=NODE)))
        assert obs.wait("TSC_ROBOT_HEARTBEAT", lambda v: v["State"] == 4, 10)
        ans = send_and_wait(host, obs, frame("TSC_ESTOP", dict(Command=2, TargetNode=NODE)), "TSC_ACK")
        assert ans is not None and ans["Result"] == 0
        assert obs.wait("TSC_ROBOT_HEARTBEAT", lambda v: v["State"] == 1, 10)
        host.inner.send = send_raw
        for a, b in zip(log_lines, log_lines[1:]):
            if b.arbitration_id == sec.AUTH_ID and a.arbitration_id not in (sec.AUTH_ID, sec.SYNC_ID):
                recorded.append((a, b))
        assert len(recorded) >= 23, [hex(m.arbitration_id) for m in log_lines]
        logfile = OUT / "earlier-run.log"
        with can.Logger(str(logfile)) as w:
            for m in log_lines:
                if m.arbitration_id == 0 and m.data[0] == 1:
                    continue  # the open STOP: anyone may stop a robot (the accepted denial of service)
                m.channel = CHANNEL
                w(m)
        time.sleep(0.5)
        before = snapshot(obs)
        assert before["state"] == 1

        def attack(part, attempts, make):
            t0 = time.monotonic()
            for i in range(attempts):
                for m in make(i):
                    attacker.send(m)
                if i % 20 == 19:
                    time.sleep(0.01)  # about 1,000 frames/s: what the robot's socket takes whole
            record(part, attempts, judge(obs, before, t0))

        attack("forged waypoints (random payload and MAC)", n_of(800),
               lambda i: [random_waypoint(rng), random_auth(rng)])
        attack("forged configuration pages", n_of(800), lambda i: [random_config(rng), random_auth(rng)])
        attack("forged pose fixes and CLEARs", n_of(200),
               lambda i: [frame("TSC_POSE_FIX", dict(X_m=rng.uniform(-9, 9), Y_m=1, Theta_rad=0, ThetaValid=1,
                                                     Weight=1), NODE) if i % 2 else
                          frame("TSC_ESTOP", dict(Command=2, TargetNode=NODE)), random_auth(rng)])
        attack("replays of this run's frames (stale freshness)", n_of(400),
               lambda i: list(recorded[i % len(recorded)]))

        def flipped(i):
            f = random_waypoint(rng) if i % 2 else random_config(rng)
            good = host.engine.seal(f)  # the key holder's frame, tampered with before it is seen
            bit = rng.randrange(64 + 64)
            target = good[0] if bit < 64 else good[1]
            data = bytearray(target.data)
            data[(bit % 64) // 8 % len(data)] ^= 1 << (bit % 8)
            target.data = data
            return good
        attack("flipped bits (payload or MAC)", n_of(400), flipped)
        attack("missing authenticators", n_of(300), lambda i: [host.engine.seal(random_waypoint(rng))[0]])
        t0 = time.monotonic()
        late = n_of(15)
        for i in range(late):
            f, a = host.engine.seal(random_config(rng))
            attacker.send(f)
            time.sleep(0.25)  # 1 s of the robot's time at speed-up 4: past its 250 ms hold
            attacker.send(a)
        record("late authenticators", late, judge(obs, before, t0))
        other = bytearray(sec.load_key(KEY))
        other[0] ^= 0x40
        evil = sec.SecureBus(socket_bus(), sec.derive(bytes(other), 0))
        evil.handshake(NODE, 1.0)
        t0 = time.monotonic()
        wrong = n_of(300)
        for i in range(wrong):
            evil.send(random_waypoint(rng) if i % 3 else random_config(rng))
            if i % 20 == 19:
                evil.recv(0.01)
        evil.shutdown()
        record("the wrong fleet key", wrong, judge(obs, before, t0))
        t0 = time.monotonic()
        plays = n_of(3)
        for _ in range(plays):
            player = subprocess.run(["canplayer", "-I", str(logfile), f"{CHANNEL}={CHANNEL}"], capture_output=True,
                                    text=True, timeout=120)
            assert player.returncode == 0, player.stderr
        record("canplayer replay of the earlier run's log", plays * len(recorded), judge(obs, before, t0))
        diag = obs.wait("TSC_DIAG", lambda v: "FramesRefused" in v, 5)  # DIAG is paged: the page with the count
        assert diag and diag["FramesRefused"] >= min(65535, sum(r["attempts"] for r in RESULTS.values()) // 2), diag
        host.recv(0.1)
        # still the real host's: a legitimate waypoint is taken
        host_still_obeyed(host, obs, 6, 0.0)
    finally:
        stop_robot(robot)

    # The robot restarts: replays before and after it re-synchronised with the live host.
    robot = start_robot("restarted")
    try:
        assert obs.wait("TSC_ROBOT_HEARTBEAT", lambda v: v["State"] == 1 and v["PlanEpoch"] == 0, 20)
        time.sleep(0.5)
        before = snapshot(obs)
        t0 = time.monotonic()
        n = n_of(100)
        for i in range(n):
            for m in recorded[i % len(recorded)]:
                attacker.send(m)
            time.sleep(0.005)
        obeyed = judge(obs, before, t0)
        host = legit_host(keys)
        t0 = time.monotonic()
        for i in range(n):
            for m in recorded[i % len(recorded)]:
                attacker.send(m)
            time.sleep(0.005)
        obeyed += judge(obs, before, t0)
        record("replays after a restart (before and after re-sync)", 2 * n, obeyed)
        host_still_obeyed(host, obs, 1, 0.2)
    finally:
        stop_robot(robot)
        attacker.shutdown()
        obs.close()
    assert all(r["obeyed"] == 0 for r in RESULTS.values()), RESULTS


def test_spoofed_telemetry_does_not_reach_the_dispatcher():
    """Two SIL robots deploy under tsc-dispatch while an attacker spoofs their poses, and
    the heartbeats and poses of a robot that does not exist: the plan is the real one."""
    rng = random.Random(15)
    OUT.mkdir(parents=True, exist_ok=True)
    robots = [(1, 1.0, 2.0, 0.15), (2, 0.5, 1.5, 0.2)]
    procs = [subprocess.Popen([str(ROBOT), "--can", CHANNEL, "--node", str(n), "--pose", f"{x},{y},0",
                               "--speed", str(v), "--profile", "unicycle", "--speedup", str(SPEEDUP),
                               "--key-file", str(KEY), "--quiet", "--traj", str(OUT / f"spoof-robot{n}.csv")],
                              stderr=subprocess.DEVNULL)
             for n, x, y, v in robots]
    log = OUT / "dispatch"
    disp = subprocess.Popen([str(DISPATCH), "--can", CHANNEL, "--clients", str(ROOT / "tests/demo/scenarios/fig6-clients.csv"),
                             "--robots", "2", "--profile", "unicycle", "--speedup", str(SPEEDUP), "--until-deployed",
                             "--timeout", "240", "--key-file", str(KEY), "--log", str(log), "--progress", "0"],
                            stderr=subprocess.PIPE, text=True)
    attacker = socket_bus()
    sent = 0
    try:
        end = time.monotonic() + 30  # attack once the dispatcher is on the bus (its heartbeat)
        while time.monotonic() < end and disp.poll() is None:
            m = attacker.recv(0.1)
            if m is not None and m.arbitration_id == HOST_HEARTBEAT_ID:
                break
        while disp.poll() is None and sent < n_of(2000):
            node = rng.choice((1, 2, 9))
            spoof = [frame("TSC_POSE", dict(X_m=rng.uniform(-5, 5), Y_m=rng.uniform(-5, 5), Theta_rad=0,
                                            Counter=rng.randrange(256)), node), random_auth(rng, node)]
            if node == 9:
                spoof += [frame("TSC_ROBOT_HEARTBEAT", dict(State=1, Profile=1, Insecure=0, FwMajor=1, FwMinor=0,
                                                            Speed_m_s=2.0, PlanEpoch=0, Counter=0), 9),
                          random_auth(rng, 9)]
            for m in spoof:
                attacker.send(m)
            sent += 1
            time.sleep(0.01)
        _, err = disp.communicate(timeout=300)
    finally:
        attacker.shutdown()
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait(15)
    assert disp.returncode == 0, err
    summary = json.loads((log / "summary.json").read_text())
    ids = sorted(r["id"] for r in summary["robots"])
    stats = re.search(r"authentication: \d+ frames verified; refused (\d+) bad MAC, (\d+) no authenticator, "
                      r"(\d+) unsynchronised, (\d+) no room", err)
    assert stats, err
    refused = sum(int(g) for g in stats.groups())
    obeyed = (9 in ids) + (0 if ids == [1, 2] else 1)
    # what the dispatcher planned from is where the robots really are
    truth = []
    for r in sorted(summary["robots"], key=lambda r: r["id"]):
        with open(OUT / f"spoof-robot{r['id']}.csv") as f:
            last = list(csv.DictReader(f))[-1]
        truth.append((float(last["x"]), float(last["y"])))
        obeyed += math.hypot(r["final"][0] - truth[-1][0], r["final"][1] - truth[-1][1]) > 0.05
    clients = read_clients(ROOT / "tests/demo/scenarios/fig6-clients.csv")
    H_true = H_of(clients, truth, [v for _, _, _, v in robots])
    assert abs(H_true - summary["H_final_s"]) <= 0.01 * H_true, (H_true, summary["H_final_s"])
    # the spoofs reached it and were refused (not all are counted: some are still held at its
    # exit, or dropped by its socket when the loaded guest falls behind)
    assert refused >= sent // 2, err
    record("spoofed telemetry to the dispatcher", sent, obeyed)
    assert obeyed == 0, (ids, err)
