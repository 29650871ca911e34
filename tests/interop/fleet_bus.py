"""The guest side of make test-interop, run inside tools/vcan-run: the demo runs, then SIL
robots on vcan0 and a candump of the bus, driven line by line by the tests (conftest.py).
Standard library only, so it starts fast in the emulated guest.

    fleet_bus.py --out DIR [--demo DEMO_DIR] [--can vcan0]

With --demo it first runs tests/demo/demo_runs.sh DEMO_DIR (the runs of `make demo`) and
prints `demo RC` (its exit status). Then it answers each line read on stdin:

    fleet           ready           candump -L of the bus started (kernel timestamps, into
                                    the guest's own /tmp: cheaper than a write over 9p per
                                    frame), and one tsc-robot-sil per robot of the fig4
                                    scenario (unicycle, speed-up 1: wall time is robot time)
    ping            pong T          T = this machine's time.time() (the tests' clock sync)
    send ID#HEX...  sent N          cansend of each frame on the bus
    log             log N           the capture so far copied to DIR/bus.log (N bytes)
    quit            bye C1 C2 ...   robots (SIGINT) and candump stopped, the robots' exit
                                    codes; the whole capture is in DIR/bus.log

An unknown command, or stdin ending before quit, is one line `error ...` and exit status 1.
The robots' stderr goes to DIR/robots.log.
"""
import argparse
import csv
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "build" / "firmware" / "tsc-robot-sil"
ROBOTS = ROOT / "tests" / "demo" / "scenarios" / "fig4-robots.csv"


def fleet_rows() -> list:
    """The fig4 robots: dicts of id, x, y, theta, speed (floats)."""
    with open(ROBOTS) as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


class Fleet:
    def __init__(self, can, out):
        self.out = out
        self.capture = Path(tempfile.mkdtemp()) / "bus.log"
        self.dump = subprocess.Popen(["stdbuf", "-oL", "candump", "-L", can], stdout=open(self.capture, "w"))
        self.log = open(out / "robots.log", "w")
        self.robots = [subprocess.Popen(
            [str(ROBOT), "--can", can, "--node", str(int(r["id"])), "--pose", f"{r['x']},{r['y']},{r['theta']}",
             "--speed", str(r["speed"]), "--profile", "unicycle", "--insecure"], stderr=self.log)
            for r in fleet_rows()]  # unauthenticated: the page under test reads the bus without a key

    def save(self):
        shutil.copyfile(self.capture, self.out / "bus.log")
        return (self.out / "bus.log").stat().st_size

    def stop(self):
        for p in self.robots:
            p.send_signal(signal.SIGINT)
        codes = [p.wait(20) for p in self.robots]
        self.dump.send_signal(signal.SIGINT)
        self.dump.wait(20)
        self.log.close()
        self.save()
        return codes


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--demo", type=Path)
    ap.add_argument("--can", default="vcan0")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.demo is not None:
        a.demo.mkdir(parents=True, exist_ok=True)
        # stdout and stdin are the tests' line protocol: not the demo's (tsc-dispatch reads
        # its stdin, and leaves it non-blocking)
        rc = subprocess.run([str(ROOT / "tests" / "demo" / "demo_runs.sh"), str(a.demo)], cwd=ROOT,
                            stdin=subprocess.DEVNULL, stdout=sys.stderr).returncode
        print(f"demo {rc}", flush=True)
    fleet = None
    for line in sys.stdin:
        cmd, *args = line.split() or [""]
        if cmd == "fleet" and fleet is None:
            fleet = Fleet(a.can, a.out)
            print("ready", flush=True)
        elif cmd == "ping":
            print(f"pong {time.time():.6f}", flush=True)
        elif cmd == "send":
            for frame in args:
                subprocess.run(["cansend", a.can, frame], check=True)
            print(f"sent {len(args)}", flush=True)
        elif cmd == "log" and fleet is not None:
            print(f"log {fleet.save()}", flush=True)
        elif cmd == "quit":
            codes = fleet.stop() if fleet is not None else []
            print("bye " + " ".join(str(c) for c in codes), flush=True)
            return 0
        else:
            print(f"error: unknown command {line.strip()!r} (or the fleet not started)", flush=True)
            break
    else:
        print("error: stdin ended before quit", flush=True)
    if fleet is not None:
        fleet.stop()
    return 1


if __name__ == "__main__":
    sys.exit(main())
