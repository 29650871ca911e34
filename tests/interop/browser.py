"""Headless Debian chromium under Playwright, and a tsc-web process to point it at."""
import json
import socket
import subprocess
import sys
import time
import urllib.request
from contextlib import contextmanager
from pathlib import Path

from playwright.sync_api import sync_playwright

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


def wait_state(port, timeout_s, proc=None):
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
def tsc_web(args, port):
    proc = subprocess.Popen([str(TSC_WEB), "--port", str(port)] + args, stderr=subprocess.PIPE, text=True)
    try:
        wait_state(port, 20, proc)
        yield proc
    finally:
        proc.terminate()
        proc.wait(10)


@contextmanager
def browser(user_data_dir):
    with sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(str(user_data_dir), executable_path=CHROMIUM, args=ARGS,
                                                   headless=True, viewport={"width": 1400, "height": 800})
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
