"""tsc-web in headless Chromium: a replay of every demo run, a missing bus, a bad clients file.

The robots the page draws must sit at the log's last poses within 1 cm, and its H readout
must match tsc-plan's H at those poses (H_start) within 0.1 %. The live-bus case, with SIL
robots on vcan and STOP ALL, is tests/interop/test_web_live.py."""
import json
import math
import subprocess
import sys
from pathlib import Path

import can
import pytest

from browser import DRAWN_JS, TSC_WEB, browser, free_port, tsc_web, wait_state
from conftest import ROOT, RUNS, RUNS_DIR, SCENARIO_OF, run_dir
from tsc_tools import proto

PLAN = ROOT / "build" / "host" / "tsc-plan"
SCEN = ROOT / "tests" / "demo" / "scenarios"
SHOTS = RUNS_DIR.parent


def last_poses(frames):
    """{node: (x, y, theta, speed)} at the end of a run, from its frames."""
    pose, speed = {}, {}
    for m in frames:
        name, node, v = proto.decode(m.arbitration_id, bytes(m.data))
        if name == "TSC_POSE":
            pose[node] = (v["X_m"], v["Y_m"], v["Theta_rad"])
        elif name == "TSC_ROBOT_HEARTBEAT":
            speed[node] = v["Speed_m_s"]
    return {n: (*pose[n], speed[n]) for n in pose}


def plan_H(clients_csv, poses, tmp_path):
    """tsc-plan's cost of exactly these poses (H_start)."""
    robots = tmp_path / "robots.csv"
    robots.write_text("id,x,y,theta,speed\n" + "".join(f"{n},{x!r},{y!r},{t!r},{v!r}\n"
                                                     for n, (x, y, t, v) in sorted(poses.items())))
    out = subprocess.run([str(PLAN), "--clients", str(clients_csv), "--robots", str(robots), "--method", "exact"],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)["H_start"]


def check_page(page, poses, clients_csv, tmp_path):
    """Drawn poses within 1 cm, H within 0.1 % of tsc-plan; returns (worst offset m, H error)."""
    drawn = page.evaluate(DRAWN_JS)
    assert sorted(int(n) for n in drawn) == sorted(poses)
    worst = max(math.hypot(drawn[str(n)][0] - p[0], drawn[str(n)][1] - p[1]) for n, p in poses.items())
    assert worst <= 0.01, f"a robot is drawn {worst * 100:.2f} cm from its bus pose"
    H_page = float(page.text_content("#H"))
    H_plan = plan_H(clients_csv, poses, tmp_path)
    err = abs(H_page - H_plan) / H_plan
    assert err <= 1e-3, f"page H {H_page} vs tsc-plan {H_plan}"
    return worst, err


@pytest.fixture(scope="module")
def chromium(tmp_path_factory):
    with browser(tmp_path_factory.mktemp("chromium-profile")) as ctx:
        yield ctx


@pytest.mark.parametrize("name", RUNS)
def test_replay_draws_the_bus_poses_and_tsc_plan_H(name, chromium, tmp_path):
    run = run_dir(name)
    clients = SCEN / f"{SCENARIO_OF[name]}-clients.csv"
    poses = last_poses(can.LogReader(str(run / "bus.log")))
    port = free_port()
    with tsc_web(["--replay", str(run / "bus.log"), "--speed", "20", "--clients", str(clients)], port):
        page = chromium.new_page()
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_function("() => window.tscView.state && window.tscView.state.bus.finished", timeout=30_000)
        page.wait_for_timeout(300)  # the final snapshot drawn
        worst, err = check_page(page, poses, clients, tmp_path)
        assert page.is_disabled("#stop-all")  # a replay has no bus to stop
        assert page.text_content("#source") == "replay (finished)"
        rows = page.eval_on_selector_all("#robots tbody tr", "rs => rs.map(r => r.cells[1].textContent)")
        assert len(rows) == len(poses) and all(s in ("HOLD", "IDLE", "TRACKING") for s in rows), rows
        page.screenshot(path=str(SHOTS / f"web-replay-{name}.png"))
        page.close()
    print(f"\n{name}: replay drawn within {worst * 1000:.2f} mm of the bus poses, H within {err * 100:.4f} %")


def test_missing_bus_is_told_on_the_page(chromium):
    port = free_port()
    # No SocketCAN here (or no such interface): python-can cannot open it.
    with tsc_web(["-i", "socketcan", "-c", "nosuchcan7"], port):
        page = chromium.new_page()
        page.goto(f"http://127.0.0.1:{port}/")
        page.wait_for_selector("#banner.error", timeout=10_000)
        text = page.text_content("#banner")
        assert text.startswith("No bus: cannot open the bus (interface socketcan, channel nosuchcan7)"), text
        assert page.is_disabled("#stop-all")
        page.close()


def test_bad_clients_file_is_refused_before_serving(tmp_path):
    bad = tmp_path / "clients.csv"
    bad.write_text("x,y,w\n1,2,1\n3,oops,1\n")
    done = subprocess.run([str(TSC_WEB), "--clients", str(bad), "--port", str(free_port()), "-i", "virtual"],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 2
    assert done.stderr.strip() == f"tsc-web: --clients: {bad}:3: field 'y': not a number: 'oops'"
    bad.write_text("a,b\n1,2\n")
    done = subprocess.run([str(TSC_WEB), "--clients", str(bad), "-i", "virtual"], capture_output=True, text=True, timeout=30)
    assert done.returncode == 2 and f"{bad}:1: header" in done.stderr
