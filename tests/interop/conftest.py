"""The demo pipeline's runs and a live SIL fleet, read by tools that are not ours (make test-interop).

One tools/vcan-run guest serves the whole session (one boot): fleet_bus.py in it first runs
tests/demo/demo_runs.sh (the three runs `make demo` makes: SIL robots and tsc-dispatch on
vcan) into out/test-interop/demo, whose bus.log and summary.json the reader, MCAP and replay
tests read; then, for test_web_live.py, it starts a SIL fleet on the same bus, which
`vcan-run --slcan` makes reachable here. TSC_INTEROP_RUNS points the reader tests at other
runs (e.g. out/demo) and skips the demo in the guest."""
import atexit
import os
import queue
import subprocess
import sys
import threading
import time
from pathlib import Path

from browser import free_port

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(os.environ.get("TSC_INTEROP_OUT", ROOT / "out" / "test-interop")).resolve()
RUNS_DIR = Path(os.environ.get("TSC_INTEROP_RUNS", OUT / "demo"))
RUNS = ("fig4-direct", "fig4-paper", "fig6-kobuki")
SCENARIO_OF = {"fig4-direct": "fig4", "fig4-paper": "fig4", "fig6-kobuki": "fig6"}
FLEET_DBC = ROOT / "proto" / "tsc_fleet.dbc"
LIVE_OUT = OUT / "live"
VCAN_RUN = ROOT / "tools" / "vcan-run"
DEMO_TIMEOUT_S = 600  # boot and the three runs: about 1 minute, several when the machine is loaded


class Guest:
    """fleet_bus.py in tools/vcan-run (always the QEMU guest: --slcan needs it), spoken to
    line by line; the guest's vcan0 is an SLCAN adapter at 127.0.0.1:slcan_port."""

    def __init__(self, demo):
        LIVE_OUT.mkdir(parents=True, exist_ok=True)
        self.slcan_port = free_port()
        self.stderr = open(OUT / "vcan-run.log", "w")
        cmd = [sys.executable, str(Path(__file__).with_name("fleet_bus.py")), "--out", str(LIVE_OUT)]
        if demo:
            cmd += ["--demo", str(RUNS_DIR)]
        self.proc = subprocess.Popen(
            [str(VCAN_RUN), "-q", "--force-vm", "--slcan", str(self.slcan_port), "--rw", str(OUT),
             "--timeout", "1500", "--"] + cmd,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.stderr, text=True, bufsize=1, cwd=ROOT)
        self.lines = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()
        self.demo = demo
        self.demo_status = None

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line.strip())
        self.lines.put(None)

    def answer(self, timeout_s):
        try:
            line = self.lines.get(timeout=timeout_s)
        except queue.Empty:
            raise AssertionError(f"the guest said nothing in {timeout_s} s") from None
        assert line is not None, f"the guest ended: {(OUT / 'vcan-run.log').read_text()}"
        assert not line.startswith("error"), line
        return line

    def demo_done(self):
        """Waits for the demo runs (the guest's first line), once; True when they passed."""
        if self.demo and self.demo_status is None:
            self.demo_status = self.answer(DEMO_TIMEOUT_S)
        return not self.demo or self.demo_status == "demo 0"

    def ask(self, line, timeout_s=60):
        try:
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            said = []
            while not self.lines.empty():
                said.append(self.lines.get())
            raise AssertionError(f"the guest has ended (status {self.proc.wait()}); it said {said}") from None
        return self.answer(timeout_s)

    def clock_offset(self, pings=20):
        """(guest clock - this clock, uncertainty) in s, from the ping with the shortest
        round trip: the guest read its clock somewhere inside that round trip."""
        best = None
        for _ in range(pings):
            t1 = time.time()
            tg = float(self.ask("ping").split()[1])
            t2 = time.time()
            if best is None or t2 - t1 < best[1]:
                best = (tg - (t1 + t2) / 2, t2 - t1)
        return best[0], best[1] / 2

    def close(self):
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.stderr.close()


_guest = []


def shared_guest() -> Guest:
    """The session's guest, started on first use (with the demo runs unless
    TSC_INTEROP_RUNS names runs already made); closed when the session ends."""
    if not _guest:
        _guest.append(Guest(demo="TSC_INTEROP_RUNS" not in os.environ))
        atexit.register(_guest[0].close)
    return _guest[0]


def run_dir(name):
    """A demo run's folder, once the guest has made it."""
    if "TSC_INTEROP_RUNS" not in os.environ:
        g = shared_guest()
        assert g.demo_done(), f"{g.demo_status}: see {RUNS_DIR}/*/dispatch.log and {OUT}/vcan-run.log"
    d = RUNS_DIR / name
    assert (d / "bus.log").is_file(), f"{d}/bus.log is missing: run 'make test-interop' (or set TSC_INTEROP_RUNS)"
    return d
