"""bench-vcan: what a tools/vcan-run guest costs, measured against this machine.

Prints medians of REPEAT runs: boot to command and whole-run time of a trivial command,
a python-can round trip, the guest/native ratio of a CPU-bound loop, a 100 Hz loop's
worst lateness, and -smp 1 against -smp 2 on five CPU-bound processes (four
SIL robots and a host). Run from the repository root (make bench-vcan).

With --guest WHAT it is the part that runs inside the guest.
"""

from __future__ import annotations

import os
import re
import statistics
import subprocess
import sys
import time
from typing import Any

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RUN = os.path.join(REPO, "tools", "vcan-run")
PY = os.path.join(REPO, ".venv", "bin", "python")
ME = os.path.relpath(os.path.abspath(__file__), REPO)
REPEAT = 3
LOOP_N = 1_000_000
WORKERS = 5
GUEST_RUNS = 5 * REPEAT  # trivial, python-can, cpu+lateness, and -smp 1 and 2 interleaved
BAR: Any = None  # the tqdm bar of the host part (drawn only on a terminal)


def cpu_loop() -> float:
    t = time.perf_counter()
    sum(i * i for i in range(LOOP_N))
    return time.perf_counter() - t


def guest_part(what: str) -> None:
    if what == "cpu":
        print("cpu %.4f" % cpu_loop())
    elif what == "cpu+lateness":
        print("cpu %.4f" % cpu_loop())
        guest_part("lateness")
    elif what == "parallel":
        t = time.monotonic()
        procs = [
            subprocess.Popen([sys.executable, ME, "--guest", "cpu"], stdout=subprocess.DEVNULL) for _ in range(WORKERS)
        ]
        for p in procs:
            p.wait()
        print("parallel %.4f" % (time.monotonic() - t))
    elif what == "lateness":
        period, worst = 0.01, 0.0
        deadline = time.monotonic()
        for _ in range(300):  # 3 s of a 100 Hz loop sleeping to absolute deadlines
            deadline += period
            time.sleep(max(0.0, deadline - time.monotonic()))
            worst = max(worst, time.monotonic() - deadline)
        print("lateness %.6f" % worst)
    elif what == "pycan":
        t0 = time.monotonic()
        import can  # timed: python-can's import is most of its start-up

        with (
            can.Bus(interface="socketcan", channel="vcan0", ignore_config=True) as a,
            can.Bus(interface="socketcan", channel="vcan0", ignore_config=True) as b,
        ):
            t1 = time.monotonic()
            rtts = []
            for i in range(200):
                t = time.perf_counter()
                a.send(can.Message(arbitration_id=0x100 + (i & 0xFF), data=bytes(8), is_extended_id=False))
                got = b.recv(2.0)
                rtts.append(time.perf_counter() - t)
                assert got is not None and got.arbitration_id == 0x100 + (i & 0xFF)
        print("import+open %.4f rtt_median %.6f rtt_max %.6f" % (t1 - t0, statistics.median(rtts), max(rtts)))


def run(args: list[str]) -> tuple[float, str, str]:
    t = time.monotonic()
    r = subprocess.run([RUN] + args, capture_output=True, text=True, cwd=REPO)
    if r.returncode != 0:
        sys.exit("bench-vcan: %s failed (%d):\n%s" % (args, r.returncode, r.stderr))
    BAR.update()
    return time.monotonic() - t, r.stdout, r.stderr


def say(line: str) -> None:
    """A result line on stdout, around the bar."""
    BAR.write(line, file=sys.stdout)


def boot_to_command(stderr: str) -> float:
    m = re.search(r"boot to command ([\d.]+) s", stderr)
    return float(m.group(1)) if m else float("nan")


def main() -> None:
    global BAR
    from tsc_tools.cli import progress  # host part only: the guest part stays light to import

    BAR = progress(desc="bench-vcan: guest runs", total=GUEST_RUNS, unit="run")
    load = os.getloadavg()[0]
    walls, boots = [], []
    for _ in range(REPEAT):
        wall, _, err = run(["-v", "--", "true"])
        walls.append(wall)
        boots.append(boot_to_command(err))
    say(
        "bench-vcan: mode %s, host cpus %d, load average %.1f, %d repeats (medians)"
        % ("vm" if "vm (" in err else "native", os.cpu_count() or 1, load, REPEAT)
    )
    say(
        "trivial command: whole run %.2f s, boot to command %.2f s"
        % (statistics.median(walls), statistics.median(boots))
    )

    walls, lines = [], []
    for _ in range(REPEAT):
        wall, out, _ = run(["--", PY, ME, "--guest", "pycan"])
        walls.append(wall)
        lines.append(out.split())
    med = lambda k: statistics.median(float(words[words.index(k) + 1]) for words in lines)  # noqa: E731
    say(
        "python-can: whole run %.2f s; in the guest import+open %.2f s, round trip median %.3f ms "
        "(max %.3f ms over 200)"
        % (statistics.median(walls), med("import+open"), 1e3 * med("rtt_median"), 1e3 * med("rtt_max"))
    )

    native_cpu = statistics.median(cpu_loop() for _ in range(REPEAT))
    runs = [run(["--", PY, ME, "--guest", "cpu+lateness"])[1].split() for _ in range(REPEAT)]
    guest_cpu = statistics.median(float(r[r.index("cpu") + 1]) for r in runs)
    late = statistics.median(float(r[r.index("lateness") + 1]) for r in runs)
    say(
        "CPU-bound Python loop: guest %.3f s, native %.3f s: guest/native %.1fx"
        % (guest_cpu, native_cpu, guest_cpu / native_cpu)
    )
    say("100 Hz sleep loop in an otherwise idle guest (Python): worst lateness %.2f ms over 3 s" % (1e3 * late))

    par: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(REPEAT):  # interleaved, so a load change on the machine hits both
        for smp in (1, 2):
            par[smp].append(float(run(["--smp", str(smp), "--", PY, ME, "--guest", "parallel"])[1].split()[1]))
    p1, p2 = statistics.median(par[1]), statistics.median(par[2])
    say(
        "%d CPU-bound processes in the guest: -smp 1 %.2f s, -smp 2 %.2f s: speed-up %.2fx" % (WORKERS, p1, p2, p1 / p2)
    )
    say("bench-vcan: load average at the end %.1f (other work on this machine skews all of it)" % os.getloadavg()[0])
    BAR.close()


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--guest":
        guest_part(sys.argv[2])
    else:
        main()
