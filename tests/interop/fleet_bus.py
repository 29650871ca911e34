"""The bus side of the live browser test, run inside tools/vcan-run: SIL robots on vcan0 and
a candump of the bus, driven line by line by test_web_live.py. Standard library only, so it
starts fast in the emulated guest.

    fleet_bus.py --out DIR [--can vcan0]

Starts `candump -L` of the bus (kernel timestamps, a line at a time, into the guest's own
/tmp: cheaper than a write over 9p per frame) and one tsc-robot-sil per robot of the fig4
scenario (unicycle, speed-up 1: wall time is robot time), prints `ready`, then answers each
line read on stdin:

    ping            pong T          T = this machine's time.time() (the test's clock sync)
    send ID#HEX...  sent N          cansend of each frame on the bus
    log             log N           the capture so far copied to DIR/bus.log (N bytes)
    quit            bye C1 C2 ...   robots (SIGINT) and candump stopped, their exit codes;
                                    the whole capture is in DIR/bus.log

Anything else, or a failure, is one line `error ...` and exit status 1. The robots'
stderr goes to DIR/robots.log.
"""
import argparse
import csv
import shutil
import signal
import tempfile
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "build" / "firmware" / "tsc-robot-sil"
ROBOTS = ROOT / "tests" / "demo" / "scenarios" / "fig4-robots.csv"


def fleet_rows() -> list:
    """The fig4 robots: dicts of id, x, y, theta, speed (floats)."""
    with open(ROBOTS) as f:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--can", default="vcan0")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    capture = Path(tempfile.mkdtemp()) / "bus.log"
    dump = subprocess.Popen(["stdbuf", "-oL", "candump", "-L", a.can], stdout=open(capture, "w"))
    log = open(a.out / "robots.log", "w")
    robots = [subprocess.Popen(
        [str(ROBOT), "--can", a.can, "--node", str(int(r["id"])), "--pose", f"{r['x']},{r['y']},{r['theta']}",
         "--speed", str(r["speed"]), "--profile", "unicycle"], stderr=log)
        for r in fleet_rows()]

    def stop():
        for p in robots:
            p.send_signal(signal.SIGINT)
        codes = [p.wait(20) for p in robots]
        dump.send_signal(signal.SIGINT)
        dump.wait(20)
        log.close()
        shutil.copyfile(capture, a.out / "bus.log")
        return codes

    print("ready", flush=True)
    for line in sys.stdin:
        cmd, *args = line.split()
        if cmd == "ping":
            print(f"pong {time.time():.6f}", flush=True)
        elif cmd == "send":
            for frame in args:
                subprocess.run(["cansend", a.can, frame], check=True)
            print(f"sent {len(args)}", flush=True)
        elif cmd == "log":
            shutil.copyfile(capture, a.out / "bus.log")
            print(f"log {(a.out / 'bus.log').stat().st_size}", flush=True)
        elif cmd == "quit":
            print("bye " + " ".join(str(c) for c in stop()), flush=True)
            return 0
        else:
            print(f"error: unknown command {line.strip()!r}", flush=True)
            break
    else:
        print("error: stdin ended before quit", flush=True)
    stop()
    return 1


if __name__ == "__main__":
    sys.exit(main())
