"""Duplicated and reordered frames: no waypoint is executed twice or out of order.

Two runs through tsc-can-bridge with duplication and reordering both ways:

- a scripted host (python-can on the host bus) fires each robot's whole plan at once, two
  epochs, the second while the first is being driven, and retransmits until every waypoint is
  acknowledged, so copies, overtaken frames and late frames of the old epoch reach the robots;
- tsc-dispatch in paper mode (one waypoint per iteration) deploying the fleet.

The proof is read from a capture of the robot-side bus, i.e. what the robots really received
and answered: per robot and epoch the OK acknowledgements are seq 0, 1, 2, ... once each, in
that order; the epochs a robot adopts only move forward; and between two adoptions the Seq of
its TSC_STATUS (the waypoint it drives to) never goes down and names only acknowledged
waypoints. The node's queue rules (firmware/core/tsc_wpq.h) promise this; this is the end-to-end
check.
"""
import math
import time

import can
import pytest

import faultlib as fl
from tsc_tools import proto

FAULTS = ["--dup", "0.3", "--dup-gap-ms", "20", "--reorder", "0.3", "--reorder-frames", "3",
          "--reorder-max-ms", "60"]
OK, DUPLICATE, STALE_EPOCH, OUT_OF_ORDER = 0, 1, 2, 3
ACK_BASE = proto.frame_id(proto.message("TSC_WAYPOINT_ACK"))
STATUS_BASE = proto.frame_id(proto.message("TSC_STATUS"))
HOLD = 3
RESEND_S = 0.15  # wall


def epoch_newer(a, b):
    """16-bit serial arithmetic, as the node compares epochs."""
    return 0 < (a - b) & 0xFFFF < 0x8000


def result_names(counts):
    choices = proto.message("TSC_WAYPOINT_ACK").get_signal_by_name("Result").choices
    return {str(choices[k]): v for k, v in sorted(counts.items())}


def analyse(frames):
    """Per node, from a robot-side capture (bus order): what arrived, what was answered, what
    the status reported. Asserts the ordering rules and returns counts."""
    nodes = {}
    for _, name, node, v in frames:
        n = nodes.setdefault(node, dict(received={}, ok={}, answers={}, epochs=[], status=[],
                                        late=0, seen_max={}))
        if name == "TSC_WAYPOINT":
            key = (v["PlanEpoch"], v["Seq"])
            n["received"][key] = n["received"].get(key, 0) + 1
            top = n["seen_max"].get(v["PlanEpoch"], -1)
            n["late"] += 1 if v["Seq"] < top else 0
            n["seen_max"][v["PlanEpoch"]] = max(top, v["Seq"])
        elif name == "TSC_WAYPOINT_ACK":
            n["answers"][v["Result"]] = n["answers"].get(v["Result"], 0) + 1
            if v["Result"] == OK:
                e, s = v["PlanEpoch"], v["Seq"]
                n["ok"].setdefault(e, []).append(s)
                if s == 0:
                    if n["epochs"]:
                        assert epoch_newer(e, n["epochs"][-1]), (node, n["epochs"], e)
                    n["epochs"].append(e)
                    n["status"].append([])
        elif name == "TSC_STATUS" and n["status"]:
            n["status"][-1].append((v["State"], v["Seq"], v["Final"]))
    for node, n in nodes.items():
        for e, seqs in n["ok"].items():
            assert seqs == list(range(len(seqs))), (node, e, seqs)  # each once, in order, no gap
        for e, statuses in zip(n["epochs"], n["status"]):
            seqs = [s for _, s, _ in statuses]
            assert seqs == sorted(seqs), (node, e, seqs)  # never back to an earlier waypoint
            assert set(seqs) <= set(n["ok"][e]), (node, e, seqs, n["ok"][e])
    return nodes


def duplicates(nodes):
    return sum(c - 1 for n in nodes.values() for c in n["received"].values())


# ---- the scripted host: whole plans at once ------------------------------------------------

def plan(robot, epoch, n, heading_sign):
    """n waypoints from the robot's start along its heading (or back), zig-zag 0.15 m."""
    x0, y0, th = robot["x"], robot["y"], robot["theta"]
    out = []
    for k in range(n):
        d = heading_sign * 0.45 * (k + 1)
        side = 0.15 * (1 if k % 2 == 0 else -1)
        x = x0 + d * math.cos(th) - side * math.sin(th)
        y = y0 + d * math.sin(th) + side * math.cos(th)
        out.append(dict(PlanEpoch=epoch, Seq=k, Final=int(k == n - 1), X_m=round(x, 3), Y_m=round(y, 3)))
    return out


def deliver(bus, plans, timeout_s=30):
    """Sends every waypoint of plans {node: [values]} at once, then resends the unanswered ones
    every RESEND_S until each got OK or DUPLICATE. Returns every answer heard."""
    frames = {}
    for node, wps in plans.items():
        for w in wps:
            fid, data = proto.encode("TSC_WAYPOINT", w, node)
            frames[(node, w["PlanEpoch"], w["Seq"])] = can.Message(arbitration_id=fid, data=data,
                                                                   is_extended_id=False)
    pending = dict(frames)
    answers = []
    deadline = time.monotonic() + timeout_s
    next_send = 0.0
    while pending and time.monotonic() < deadline:
        if time.monotonic() >= next_send:
            for key in sorted(pending):
                bus.send(pending[key])
            next_send = time.monotonic() + RESEND_S
        msg = bus.recv(0.02)
        if msg is None or msg.arbitration_id & 0x780 != ACK_BASE:
            continue
        name, node, v = proto.decode(msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_remote_frame)
        answers.append((node, v["PlanEpoch"], v["Seq"], v["Result"]))
        if v["Result"] in (OK, DUPLICATE):
            pending.pop((node, v["PlanEpoch"], v["Seq"]), None)
    assert not pending, f"never acknowledged: {sorted(pending)}"
    return answers


def wait_hold(bus, goals, timeout_s=30):
    """Reads TSC_STATUS on the host bus until every node of goals {node: last seq} has reported
    HOLD at its final waypoint (the robots avoid each other, so how long the drive takes
    depends on the load of the machine; a fixed sleep would not do). Returns the nodes that
    never did."""
    waiting = dict(goals)
    deadline = time.monotonic() + timeout_s
    while waiting and time.monotonic() < deadline:
        msg = bus.recv(0.05)
        if msg is None or msg.arbitration_id & 0x780 != STATUS_BASE:
            continue
        _, node, v = proto.decode(msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_remote_frame)
        if node in waiting and v["State"] == HOLD and v["Final"] == 1 and v["Seq"] == waiting[node]:
            waiting.pop(node)
    return sorted(waiting)


@pytest.fixture(scope="module")
def burst():
    tag = "order-burst"
    bridge = fl.Bridge(tag, ["--seed", "3"] + FAULTS)
    capture = fleet = bus = None
    try:
        capture = fl.Capture(fl.OUT / f"{tag}-robot-bus.log", fl.ROBOT_BUS)
        fleet = fl.start_fleet(tag, key=None)  # insecure: see the module's docstring
        robots = {r["id"]: r for r in fleet.robots}
        bus = can.Bus(interface="socketcan", channel=fl.HOST_BUS, ignore_config=True,
                      can_filters=[{"can_id": ACK_BASE, "can_mask": 0x780, "extended": False},
                                   {"can_id": STATUS_BASE, "can_mask": 0x780, "extended": False}])
        time.sleep(1.0)  # the robots are up (their start-up check takes 0.25 s)
        first = {n: plan(r, 1, 8, +1) for n, r in robots.items()}
        answers = deliver(bus, first)
        time.sleep(1.0)  # 4 s simulated: about half of the first plan driven
        second = {n: plan(r, 2, 4, -1) for n, r in robots.items()}
        answers += deliver(bus, second)
        never_held = wait_hold(bus, {n: len(w) - 1 for n, w in second.items()})
        time.sleep(0.5)  # a few more statuses in the capture, all HOLD
    except BaseException:
        bridge.kill()
        raise
    finally:
        if bus is not None:
            bus.shutdown()
        fl.stop_all(fleet)
        frames, refused = capture.stop() if capture else ([], [])
    return dict(frames=frames, refused=refused, answers=answers, second=second, fleet=fleet, bridge=bridge.stop(),
                never_held=never_held)


def test_burst_order_rules_hold_at_every_robot(burst):
    assert not burst["refused"], burst["refused"][:3]
    nodes = analyse(burst["frames"])
    assert set(nodes) == {1, 2, 3, 4}
    for node, n in nodes.items():
        assert n["epochs"] == [1, 2], (node, n["epochs"])
        assert n["ok"][2] == [0, 1, 2, 3], (node, n["ok"])
        assert n["ok"][1] == list(range(8)), (node, n["ok"])
    for node, (rc, err) in burst["fleet"].exits.items():
        assert rc == 0, (node, err)


def test_burst_faults_reached_the_robots(burst):
    nodes = analyse(burst["frames"])
    b = burst["bridge"]
    assert b["to_robot"]["duplicated"] > 0 and b["to_robot"]["held_back"] > 0, b["to_robot"]
    assert b["to_host"]["duplicated"] > 0 and b["to_host"]["held_back"] > 0, b["to_host"]
    assert duplicates(nodes) > 0
    late = sum(n["late"] for n in nodes.values())
    assert late > 0, "no waypoint arrived after a later one of its epoch"
    answers = {}
    for n in nodes.values():
        for result, count in n["answers"].items():
            answers[result] = answers.get(result, 0) + count
    assert answers.get(DUPLICATE, 0) > 0 and answers.get(OUT_OF_ORDER, 0) > 0, answers
    fl.write_result("order-burst", {"bridge": {w: b[w] for w in ("to_robot", "to_host")},
                                    "waypoint_copies_at_robots": duplicates(nodes), "late_arrivals": late,
                                    "answers": result_names(answers), "crashes": fl.crashes(burst["fleet"])})


def test_burst_every_robot_ends_at_its_second_plan(burst):
    last_status, last_pose = {}, {}
    for _, name, node, v in burst["frames"]:
        if name == "TSC_STATUS":
            last_status[node] = v
        elif name == "TSC_POSE":
            last_pose[node] = v
    assert not burst["never_held"], f"never reported HOLD at the end of the second plan: {burst['never_held']}"
    for node, wps in burst["second"].items():
        st = last_status[node]
        assert st["State"] == 3 and st["Seq"] == 3 and st["Final"] == 1, (node, st)  # HOLD at seq 3
        goal = wps[-1]
        p = last_pose[node]
        assert math.hypot(p["X_m"] - goal["X_m"], p["Y_m"] - goal["Y_m"]) < 0.03, (node, p, goal)


# ---- the dispatcher, paper mode ----------------------------------------------------------------

@pytest.fixture(scope="module")
def paper():
    tag = "order-paper"
    bridge = fl.Bridge(tag, ["--seed", "4"] + FAULTS)
    capture = fleet = d = None
    try:
        capture = fl.Capture(fl.OUT / f"{tag}-robot-bus.log", fl.ROBOT_BUS)
        fleet = fl.start_fleet(tag, key=None)
        d = fl.start_dispatch(["--clients", str(fl.CLIENTS), "--robots-file", str(fl.ROBOTS), "--robots", "4",
                               "--mode", "paper", "--until-deployed", "--timeout", "200"], fl.OUT / tag, key=None)
        rc = d.wait(120)
    except BaseException:
        bridge.kill()
        raise
    finally:
        fl.stop_all(d, fleet)
        frames, refused = capture.stop() if capture else ([], [])
    return dict(rc=rc, err=d.stderr(), summary=fl.td.load_summary(fl.OUT / tag), frames=frames, refused=refused,
                fleet=fleet, bridge=bridge.stop())


def test_paper_mode_deploys_through_duplicates_and_reordering(paper):
    assert paper["rc"] == 0, paper["err"]
    s = paper["summary"]
    assert s["deployed"] is True
    assert not paper["refused"], paper["refused"][:3]
    nodes = analyse(paper["frames"])
    # what the robots acknowledged is exactly what the dispatcher recorded as sent, once each
    for r in s["robots"]:
        sent = sorted((w["epoch"], w["seq"]) for w in r["waypoints"])
        acked = sorted((e, q) for e, seqs in nodes[r["id"]]["ok"].items() for q in seqs)
        assert acked == sent, (r["id"], acked, sent)
        assert len(sent) >= 2
    b = paper["bridge"]
    assert b["to_robot"]["duplicated"] > 0 and b["to_host"]["held_back"] > 0
    assert duplicates(nodes) > 0
    fl.write_result("order-paper", {"bridge": {w: b[w] for w in ("to_robot", "to_host")},
                                    "waypoints": sum(len(r["waypoints"]) for r in s["robots"]),
                                    "waypoint_copies_at_robots": duplicates(nodes),
                                    "late_arrivals": sum(n["late"] for n in nodes.values()),
                                    "epochs": s["epochs"], "deployment_time_s": s["deployment_time_s"],
                                    "crashes": fl.crashes(paper["fleet"], [("dispatcher", paper["rc"])])})
