"""Headless Debian chromium under Playwright, a tsc-web process to point it at, and the
checks of what the page draws against the bus (poses) and tsc-plan (H)."""
import json
import math
import os
import socket
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path

from playwright.sync_api import sync_playwright

from tsc_tools import proto

ROOT = Path(__file__).resolve().parents[2]
PLAN = ROOT / "build" / "host" / "tsc-plan"
SCEN = ROOT / "tests" / "demo" / "scenarios"
CHROMIUM = "/usr/bin/chromium"
# Headless as root, and quiet on a closed network: without the background-networking flags
# chromium's own update and sync requests are refused and slow everything down.
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
TSC_WEB = Path(sys.executable).parent / "tsc-web"


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_state(port: int, timeout_s: float, proc=None) -> dict:
    """tsc-web's /api/state once it answers."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"tsc-web exited {proc.returncode}: {proc.stderr.read()}")
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/state", timeout=2) as r:
                return json.loads(r.read())
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"tsc-web on port {port} did not answer in {timeout_s} s")


@contextmanager
def tsc_web(args, port, start_timeout_s=20.0):
    """tsc-web on 127.0.0.1:port, once it answers (in the QEMU guest its imports alone take
    tens of seconds: give a start_timeout_s to match)."""
    proc = subprocess.Popen([str(TSC_WEB), "--port", str(port)] + args, stderr=subprocess.PIPE, text=True)
    try:
        wait_state(port, start_timeout_s, proc)
        yield proc
    finally:
        proc.terminate()
        proc.wait(10)


@contextmanager
def browser(user_data_dir, launch_timeout_s=30.0):
    """A fresh chromium profile in user_data_dir (a local file system: chromium binds unix
    sockets next to it, which 9p cannot hold), with HOME there too, so nothing of the
    user's home is read or written."""
    env = dict(os.environ, HOME=str(user_data_dir))
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(str(user_data_dir), executable_path=CHROMIUM, args=ARGS,
                                                   headless=True, viewport={"width": 1400, "height": 800},
                                                   env=env, timeout=launch_timeout_s * 1000)
        try:
            yield ctx
        finally:
            ctx.close()


# The world position each robot's footprint is drawn at: the centre of its circle on screen,
# mapped back through the inverse of the field's screen transform.
DRAWN_JS = """() => {
  const world = document.getElementById('world');
  const inv = world.getScreenCTM().inverse();
  const out = {};
  for (const g of document.querySelectorAll('g.robot')) {
    const b = g.querySelector('circle.footprint').getBoundingClientRect();
    const p = new DOMPoint(b.x + b.width / 2, b.y + b.height / 2).matrixTransform(inv);
    out[g.id.slice(6)] = [p.x, p.y];
  }
  return out;
}"""


def decoded(frames, name: str) -> list:
    """[(t, node, values)] of one message, in bus order (only its frames are decoded)."""
    out = []
    for m in frames:
        msg, _ = proto.find(m.arbitration_id)
        if msg is not None and msg.name == name:
            _, node, v = proto.decode(m.arbitration_id, bytes(m.data))
            out.append((m.timestamp, node, v))
    return out


def silences(frames, lost_after_s: float) -> dict:
    """{node: [(from, to)]}: the spans longer than lost_after_s in which a robot sent nothing
    (to: its next frame, or None past the log's end)."""
    heard = {}
    for m in frames:
        msg, node = proto.find(m.arbitration_id)
        if msg is not None and node and proto.is_per_node(msg) and "ROBOT" in msg.senders:
            heard.setdefault(node, []).append(m.timestamp)
    out = {}
    for node, ts in heard.items():
        spans = [(a, b) for a, b in zip(ts, ts[1:]) if b - a > lost_after_s] + [(ts[-1], None)]
        out[node] = spans
    return out


def false_losses(events: list, frames, lost_after_s: float) -> list:
    """The page's "not heard" events that no silence of that robot in the log explains."""
    spans = silences(frames, lost_after_s)
    bad = []
    for e in events:
        if e["kind"] == "loss" and "not heard" in e["text"]:
            node = int(e["text"].split()[1].rstrip(":"))
            if not any(a + lost_after_s <= e["t"] + 1e-6 and (b is None or e["t"] <= b)
                       for a, b in spans.get(node, [])):
                bad.append(e)
    return bad


def last_poses(frames) -> dict:
    """{node: (x, y, theta, speed)}: each robot's last TSC_POSE and heartbeat speed."""
    frames = list(frames)
    pose = {node: (v["X_m"], v["Y_m"], v["Theta_rad"]) for _, node, v in decoded(frames, "TSC_POSE")}
    speed = {node: v["Speed_m_s"] for _, node, v in decoded(frames, "TSC_ROBOT_HEARTBEAT")}
    return {n: (*pose[n], speed[n]) for n in pose if n in speed}


def plan_H(clients_csv: Path, poses: dict, tmp_path: Path) -> float:
    """tsc-plan's cost of exactly these poses (H_start)."""
    robots = tmp_path / "robots.csv"
    robots.write_text("id,x,y,theta,speed\n" + "".join(f"{n},{x!r},{y!r},{t!r},{v!r}\n"
                                                     for n, (x, y, t, v) in sorted(poses.items())))
    out = subprocess.run([str(PLAN), "--clients", str(clients_csv), "--robots", str(robots), "--method", "exact"],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)["H_start"]


def check_page(page, poses: dict, clients_csv: Path, tmp_path: Path):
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
