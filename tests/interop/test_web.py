"""tsc-web in headless Chromium: a replay of every demo run, a missing bus, a bad clients file.

The robots the page draws must sit at the log's last poses within 1 cm, and its H readout
must match tsc-plan's H at those poses (H_start) within 0.1 %. The live-bus case, with SIL
robots on vcan and STOP ALL, is tests/interop/test_web_live.py."""
import subprocess

import can
import pytest

from browser import SCEN, TSC_WEB, browser, check_page, false_losses, free_port, last_poses, tsc_web
from tsc_tools.web import LOST_AFTER_S
from conftest import RUNS, RUNS_DIR, SCENARIO_OF, run_dir

SHOTS = RUNS_DIR.parent


@pytest.fixture(scope="module")
def chromium(tmp_path_factory):
    with browser(tmp_path_factory.mktemp("chromium-profile")) as ctx:
        yield ctx


@pytest.mark.parametrize("name", RUNS)
def test_replay_draws_the_bus_poses_and_tsc_plan_H(name, chromium, tmp_path):
    run = run_dir(name)
    clients = SCEN / f"{SCENARIO_OF[name]}-clients.csv"
    frames = list(can.LogReader(str(run / "bus.log")))
    poses = last_poses(frames)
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
        # The replay's clock never runs ahead of the frames it has played, so a robot is only
        # reported lost where the log really has it silent (20x on a busy machine falls behind).
        events = page.evaluate("() => window.tscView.state.events")
        assert not false_losses(events, frames, LOST_AFTER_S), false_losses(events, frames, LOST_AFTER_S)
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
