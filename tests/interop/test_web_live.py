"""tsc-web against live SIL robots on a real vcan bus, in headless Chromium.

The robots run in the session's tools/vcan-run guest (conftest.py, fleet_bus.py: the fig4
scenario's four SIL robots on vcan0 at speed-up 1, and a candump of vcan0 with kernel
timestamps into out/test-interop/live/bus.log).
`vcan-run --slcan PORT` makes vcan0 an SLCAN serial adapter on 127.0.0.1:PORT here, and
tsc-web runs here on it (`-i slcan -c socket://127.0.0.1:PORT`, as on a USB-serial CAN
adapter), with chromium. Everything runs in the guest too, but under TCG chromium took
minutes to start and tsc-web could not keep up with the bus (tests/interop/README.md).

The page must draw the robots at their bus poses (within 1 cm) and show tsc-plan's H of
those poses (within 0.1 %), at rest and again after they were sent off (TRACKING) and
stopped by a click on STOP ALL. The click must put every robot in ESTOP within 200 ms,
measured from the click event (in the page, on this machine's clock) to each robot's
TSC_ACK of the TSC_ESTOP on vcan0 (the node latches ESTOP and acks in the same call) by
the bus's kernel timestamps (the guest's clock). The two clocks are tied by ping-pong
over vcan-run's stdin/stdout (the best of 20 before and 20 after the click); the
latency is checked with its uncertainty added. Each robot's next TSC_STATUS must report
ESTOP too. The figures go to OUT/web-live.json and on stdout."""
import io
import json
import math
import time

import can
import pytest

from browser import SCEN, browser, check_page, decoded, free_port, last_poses, tsc_web
from conftest import LIVE_OUT as OUT
from conftest import shared_guest
from fleet_bus import fleet_rows
from tsc_tools import proto

CLIENTS = SCEN / "fig4-clients.csv"
STOP_BUDGET_MS = 200.0
STATE_ESTOP = 4
EPOCH = 1
WAYPOINT_M = 5.0  # 6-10 s of TRACKING: time enough for the page to show it
PAGE_TIMEOUT_MS = 90_000


def bus_frames(guest):
    """Every frame on the bus so far (the complete lines of the candump)."""
    guest.ask("log")
    text = (OUT / "bus.log").read_text()
    return list(can.CanutilsLogReader(io.StringIO(text[:text.rfind("\n") + 1])))


def wait_for(what, timeout_s, poll_s=0.5):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = what()
        if got:
            return got
        time.sleep(poll_s)
    return what()


def at_rest(guest, nodes, quiet_s=0.6):
    """The bus poses once each robot's TSC_POSE frames of the last quiet_s agree."""
    frames = bus_frames(guest)
    if not frames:
        return None
    end = frames[-1].timestamp
    tail = [m for m in frames if m.timestamp >= end - 1.5]  # a heartbeat period (500 ms) and more
    recent = {}
    for t, node, v in decoded(tail, "TSC_POSE"):
        if t >= end - quiet_s:
            recent.setdefault(node, set()).add((v["X_m"], v["Y_m"], v["Theta_rad"]))
    poses = last_poses(tail)
    if sorted(recent) != nodes or any(len(s) != 1 for s in recent.values()) or sorted(poses) != nodes:
        return None
    return poses


def rest(guest, nodes):
    poses = wait_for(lambda: at_rest(guest, nodes), 60)
    assert poses, "the robots' poses on the bus did not settle in 60 s"
    return poses


def stop_answers(guest, nodes, since):
    """The TSC_ESTOP on the bus after `since` (guest clock), each robot's first OK TSC_ACK
    of it and the TSC_STATUS states it sent after that ack, once every robot has one."""
    frames = [m for m in bus_frames(guest) if m.timestamp >= since]
    estops = decoded(frames, "TSC_ESTOP")
    if not estops:
        return None
    t0 = estops[0][0]
    acks, status = {}, {}
    for t, node, v in decoded(frames, "TSC_ACK"):
        if t >= t0 and v["Function"] == 0 and v["Result"] == 0:
            acks.setdefault(node, t)
    for t, node, v in decoded(frames, "TSC_STATUS"):
        if node in acks and t > acks[node]:
            status.setdefault(node, []).append((t, int(v["State"])))
    return (estops, acks, status) if sorted(status) == nodes else None


def page_shows(page, nodes, state):
    """Wait until the page's table has every robot in `state`."""
    page.wait_for_function(
        "(a) => { const s = window.tscView.state; if (!s) return false;"
        " const rs = new Map(s.robots.map(r => [r.node, r.state]));"
        " return a.nodes.every(n => rs.get(n) === a.state); }",
        arg={"nodes": nodes, "state": state}, timeout=PAGE_TIMEOUT_MS)


def page_caught_up(page, poses):
    """Wait for a snapshot with every robot at exactly these bus poses, then for its drawing."""
    page.wait_for_function(
        "(w) => { const s = window.tscView.state; if (!s) return false;"
        " return Object.entries(w).every(([n, p]) => s.robots.some(r => String(r.node) === n &&"
        " r.x === p[0] && r.y === p[1])); }",
        arg={str(n): [p[0], p[1]] for n, p in poses.items()}, timeout=PAGE_TIMEOUT_MS)
    page.wait_for_timeout(300)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    guest = shared_guest()
    guest.demo_done()  # the session's guest runs the demo first (its result is the demo tests')
    with browser(tmp_path_factory.mktemp("chromium-live")) as ctx:
        assert guest.ask("fleet", 120) == "ready"
        web_port = free_port()
        with tsc_web(["-i", "slcan", "-c", f"socket://127.0.0.1:{guest.slcan_port}", "-b", "500000",
                      "--clients", str(CLIENTS)], web_port):
            yield guest, ctx, web_port
        codes = guest.ask("quit").split()[1:]
        assert codes == ["0"] * len(fleet_rows()), (OUT / "robots.log").read_text()
    guest.close()
    assert guest.proc.returncode == 0, (OUT.parent / "vcan-run.log").read_text()


def test_live_page_poses_H_and_stop_all(live, tmp_path):
    guest, ctx, port = live
    nodes = sorted(int(r["id"]) for r in fleet_rows())
    page = ctx.new_page()
    page.goto(f"http://127.0.0.1:{port}/")

    # 1. At rest: drawn where the bus says, with tsc-plan's H of those poses.
    page_shows(page, nodes, "IDLE")
    assert page.text_content("#source") == f"live: interface slcan, channel socket://127.0.0.1:{guest.slcan_port}"
    assert page.is_enabled("#stop-all")
    at_start = rest(guest, nodes)
    page_caught_up(page, at_start)
    worst_rest, err_rest = check_page(page, at_start, CLIENTS, tmp_path)

    # 2. Sent off, one final waypoint each along (1, -1): parallel paths, no two on one line.
    d = WAYPOINT_M / math.sqrt(2.0)
    frames = []
    for r in fleet_rows():
        fid, data = proto.encode("TSC_WAYPOINT", {"PlanEpoch": EPOCH, "Seq": 0, "Final": 1,
                                                  "X_m": round(r["x"] + d, 3), "Y_m": round(r["y"] - d, 3)},
                                 int(r["id"]))
        frames.append(f"{fid:03X}#{data.hex().upper()}")
    assert guest.ask("send " + " ".join(frames)) == f"sent {len(nodes)}"
    page_shows(page, nodes, "TRACKING")

    # 3. STOP ALL, clicked; the click's time on this clock (Date's), from the page's record.
    offset_before, u_before = guest.clock_offset()
    sent_before_s = time.time() + offset_before - 1.0  # guest clock: before any STOP ALL
    page.click("#stop-all")
    page.wait_for_function("() => window.tscView.stopSentAt !== null", timeout=PAGE_TIMEOUT_MS)
    click_s = page.evaluate("() => (Date.now() - performance.now() + window.tscView.stopClickedAt) / 1000")
    page_shows(page, nodes, "ESTOP")
    got = wait_for(lambda: stop_answers(guest, nodes, sent_before_s), 30)
    assert got, "no TSC_ESTOP on the bus, or not every robot acknowledged it and reported its state"
    estops, acks, status = got
    offset_after, u_after = guest.clock_offset()
    assert [v for _, _, v in estops] == [{"Command": 1, "TargetNode": 0}], estops  # one, to every robot
    offset = (offset_before + offset_after) / 2
    u = max(u_before, u_after) + abs(offset_after - offset_before) / 2 + 0.001  # + Date.now()'s 1 ms

    # 4. Stopped: drawn at the new bus poses, H again.
    stopped = rest(guest, nodes)
    moved = max(math.hypot(stopped[n][0] - at_start[n][0], stopped[n][1] - at_start[n][1]) for n in nodes)
    assert moved > 0.05, f"the robots moved only {moved:.3f} m before the stop"
    page_caught_up(page, stopped)
    worst_stop, err_stop = check_page(page, stopped, CLIENTS, tmp_path)
    note = page.text_content("#stop-note")
    page.screenshot(path=str(OUT / "web-live.png"))
    page.close()

    def ms(t_guest):
        return round((t_guest - offset - click_s) * 1000, 1)

    per_robot = {}
    for n in nodes:
        states = [s for _, s in status[n]]
        assert all(s == STATE_ESTOP for s in states), f"robot {n} after its ack: {states}"
        per_robot[n] = {"ack_ms": ms(acks[n]), "status_ms": ms(status[n][0][0])}
    report = {"robots": len(nodes), "click_to_estop_frame_ms": ms(estops[0][0]), "per_robot": per_robot,
              "clock_uncertainty_ms": round(u * 1000, 1),
              "pose_error_mm": {"at_rest": round(worst_rest * 1000, 3), "after_stop": round(worst_stop * 1000, 3)},
              "H_error_percent": {"at_rest": round(err_rest * 100, 5), "after_stop": round(err_stop * 100, 5)},
              "page_note": note}
    (OUT / "web-live.json").write_text(json.dumps(report, indent=1) + "\n")
    print("\nweb-live:", json.dumps(report))
    worst = max(r["ack_ms"] for r in per_robot.values()) + u * 1000
    assert worst <= STOP_BUDGET_MS, f"STOP ALL: {worst:.1f} ms (with the clock uncertainty) to a robot's ESTOP"
