"""Bad output paths and interfaces, which the programs meet only once the bus is open (vcan guest)."""
import subprocess

import faultlib as fl

FAST = ["--speedup", str(fl.td.SPEEDUP)]
KEY = ["--key-file", str(fl.td.KEY)]


def run(cmd, timeout=30):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout)


def test_robot_sil_names_an_unwritable_trajectory_file():
    r = run([fl.td.ROBOT, "--can", fl.ROBOT_BUS, "--node", "9", "--traj", "/proc/nope/traj.csv"] + FAST + KEY)
    assert r.returncode == 1, r.stderr
    assert "--traj /proc/nope/traj.csv" in r.stderr and "Traceback" not in r.stderr, r.stderr


def test_dispatch_names_an_unwritable_log_folder():
    r = run([fl.td.DISPATCH, "--can", fl.HOST_BUS, "--clients", fl.CLIENTS, "--log", "/proc/nope/run"] + FAST + KEY)
    assert r.returncode == 2, r.stderr
    assert "--log /proc/nope/run: cannot create it" in r.stderr, r.stderr


def test_bridge_names_a_missing_bus_and_an_unwritable_summary():
    r = run([fl.BRIDGE, "--host", fl.HOST_BUS, "--robot", "vcan9"])
    assert r.returncode == 1 and "robot side" in r.stderr and "vcan9" in r.stderr, r.stderr
    r = run([fl.BRIDGE, "--host", fl.HOST_BUS, "--robot", fl.ROBOT_BUS, "--duration", "0.2", "--summary-json",
             "/proc/nope/b.json"])
    assert r.returncode == 1 and "--summary-json /proc/nope/b.json.tmp" in r.stderr, r.stderr
    assert "tsc-can-bridge: 0.2 s" in r.stderr  # the summary still printed
