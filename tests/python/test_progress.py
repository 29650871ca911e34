"""Long commands show progress on a terminal and nothing in a pipe (tsc-plan, tsc-sim, the tqdm helper)."""
import fcntl
import json
import os
import pty
import re
import struct
import subprocess
import sys
import termios

import pytest

from conftest import ROOT, build_tool

CODE = "from tsc_tools.cli import progress\nfor _ in progress(range(3), desc='steps'): pass\n"


def big_inputs(tmp_path, n=300_000):
    clients = tmp_path / "clients.csv"
    with clients.open("w") as f:
        f.write("x,y\n")
        f.writelines(f"{i % 997 * 0.01},{i % 991 * 0.01}\n" for i in range(n))
    robots = tmp_path / "robots.csv"
    robots.write_text("id,x,y,theta,speed\n1,1,2,0,0.5\n2,5,5,0,0.8\n")
    return clients, robots


def run_with_stderr_on_a_terminal(argv):
    """(exit status, what reached the terminal) with stderr on a pty and stdout on a pipe."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal's size
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    return proc.wait(), b"".join(chunks).decode()


@pytest.mark.parametrize("method", ["exact", "global"])
def test_tsc_plan_progress_only_on_a_terminal(tmp_path, method):
    clients, robots = big_inputs(tmp_path)
    argv = [str(build_tool("host/tsc-plan")), "--clients", str(clients), "--robots", str(robots),
            "--method", method, "--out", str(tmp_path / "plan.json")]
    rc, tty = run_with_stderr_on_a_terminal(argv)
    assert rc == 0
    H = json.loads((tmp_path / "plan.json").read_text())["H"]
    # The optimizer's own stages, each first step always shown; the last pass's H is the plan's.
    if method == "global":
        assert "tsc-plan: searching, start 0 of 32, best H " in tty, tty[-400:]
    else:
        assert "searching" not in tty
    assert "tsc-plan: refining on 300000 clients, pass 0 of at most 100, H " in tty, tty[-400:]
    passes = re.findall(r"pass (\d+) of at most 100, H (\S+) s", tty)
    assert [int(k) for k, _ in passes] == sorted(int(k) for k, _ in passes)
    assert tty.endswith("\r\x1b[K"), tty[-200:]  # the line is erased at the end
    piped = subprocess.run(argv, capture_output=True, text=True)
    assert piped.returncode == 0 and piped.stderr == ""
    assert json.loads((tmp_path / "plan.json").read_text())["H"] == H  # the same plan either way


def test_tsc_sim_progress_only_on_a_terminal():
    scen = ROOT / "tests" / "demo" / "scenarios"
    argv = [str(build_tool("host/tsc-sim")), "--clients", str(scen / "fig4-clients.csv"),
            "--robots", str(scen / "fig4-robots.csv"), "--profile", "unicycle"]
    rc, tty = run_with_stderr_on_a_terminal(argv)
    assert rc == 0
    assert tty.startswith("\rtsc-sim: 0.0 of at most 600 s simulated, DISCOVERING, 0 plans, H "), tty[:200]
    assert tty.endswith("\r\x1b[K"), tty[-200:]  # erased before the summary line (on stdout)
    piped = subprocess.run(argv, capture_output=True, text=True)
    assert piped.returncode == 0 and piped.stderr == "" and "deployed at" in piped.stdout


def test_python_progress_only_on_a_terminal():
    rc, tty = run_with_stderr_on_a_terminal([sys.executable, "-c", CODE])
    assert rc == 0 and "steps:" in tty and "0/3 [00:00<?, ?step/s]" in tty, tty
    piped = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True)
    assert piped.returncode == 0 and piped.stderr == ""
