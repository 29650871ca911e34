"""Bad input on every command line and in every input file: what each program answers.

No bus is needed: every refusal here happens before a bus is opened (a bad option must give
the usage exit status 2, never the "no CAN interface" status 1 of this bus-less machine). Run
natively by `make test-fault`, before the virtual-CAN scenarios. RELIABILITY.md's tables name
these tests.
"""
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BUILD = ROOT / "build"
ROBOT = BUILD / "firmware" / "tsc-robot-sil"
DISPATCH = BUILD / "host" / "tsc-dispatch"
PLAN = BUILD / "host" / "tsc-plan"
BRIDGE = BUILD / "tests" / "tsc-can-bridge"
VENV_BIN = Path(sys.executable).parent
SCEN = ROOT / "tests" / "demo" / "scenarios"
CLIENTS = SCEN / "fig4-small-clients.csv"
ROBOTS = SCEN / "fig4-small-robots.csv"
FIXTURE_LOG = ROOT / "out" / "tools-fixture" / "bus.log"


HOME = Path(tempfile.mkdtemp(prefix="tsc-fault-home-"))  # no python-can config from the user's home
MPL = BUILD / "fault" / "mplconfig"  # matplotlib's font cache, kept between runs


def run(cmd, **kw):
    env = dict(os.environ, HOME=str(HOME), MPLCONFIGDIR=str(MPL))
    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        env.pop(var, None)
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=60, env=env, **kw)


def refused(cmd, *words, status=2):
    """The command exits `status` with one short message naming every word, no traceback."""
    r = run(cmd)
    assert r.returncode == status, (cmd, r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in r.stderr, (cmd, w, r.stderr)
    return r


# ---- tsc-robot-sil -----------------------------------------------------------------------

ROBOT_BASE = [ROBOT, "--can", "vcan0", "--node", "2", "--insecure"]


@pytest.mark.parametrize("option, value", [
    ("--node", "0"), ("--node", "128"), ("--node", "x"),
    ("--pose", "1,2"), ("--pose", "1,2,nan"), ("--pose", "600,0,0"),
    ("--speed", "0"), ("--speed", "2.5"), ("--speed", "fast"),
    ("--profile", "tank"), ("--omega-max", "0"), ("--omega-max", "21"),
    ("--loop-hz", "9"), ("--loop-hz", "1001"), ("--speedup", "0"), ("--speedup", "1001"),
    ("--traj-period", "0"), ("--duration", "-1"), ("--seed", "-1"), ("--seed", "x"),
    ("--noise", "0.6"), ("--slip", "-0.1"), ("--gyro-noise", "2"),
])
def test_robot_sil_refuses_every_bad_option_value(option, value):
    refused(ROBOT_BASE + [option, value], option, f"'{value}'")


def test_robot_sil_usage_errors():
    refused([ROBOT, "--node", "2", "--insecure"], "--can IFACE is required")
    refused([ROBOT, "--can", "vcan0", "--insecure"], "--node N is required")
    refused(ROBOT_BASE + ["--bogus"], "unknown option '--bogus'")
    refused(ROBOT_BASE + ["--speed"], "'--speed' needs a value")
    refused(ROBOT_BASE + ["extra"], "unexpected argument 'extra'")
    refused(ROBOT_BASE + ["--base", "/dev/ttyUSB9", "--speedup", "2"], "--speedup must be 1 with a real base")
    refused(ROBOT_BASE + ["--speed", "0.65"], "NO_TURN_AUTHORITY")  # kobuki: no turning authority left


# ---- tsc-dispatch ------------------------------------------------------------------------

DISPATCH_BASE = [DISPATCH, "--can", "vcan0", "--clients", CLIENTS, "--insecure"]


@pytest.mark.parametrize("option, value", [
    ("--robots", "128"), ("--robots", "x"), ("--discover-timeout", "-1"), ("--mode", "fast"),
    ("--method", "nope"), ("--restarts", "0"), ("--seed", "x"), ("--max-iter", "0"), ("--tolerance", "0"),
    ("--speedup", "0"), ("--speedup", "1e9"), ("--profile", "tank"), ("--omega-max", "0"), ("--loop-hz", "5"),
    ("--gains", "1,2"), ("--eta", "1.5"), ("--arrival", "0"), ("--watchdog-ms", "10"),
    ("--lost-timeout", "0"), ("--rto-ms", "300,200"), ("--rto-ms", "x"), ("--timeout", "0"), ("--progress", "-1"),
])
def test_dispatch_refuses_every_bad_option_value(option, value):
    refused(DISPATCH_BASE + [option, value], option, f"'{value}'")


@pytest.mark.parametrize("gains", ["0.4,2,2", "0.75,0.5,2", "0.75,2,60"])
def test_dispatch_refuses_gains_outside_the_fixed_time_conditions(gains):
    refused(DISPATCH_BASE + ["--gains", gains], "1/2 < p < 1, 1 < q <= 10, 0 <= k <= 50")


def test_dispatch_usage_and_file_errors(tmp_path):
    refused(DISPATCH_BASE + ["--robots", "0"], "--robots 0")
    refused(DISPATCH_BASE + ["--bogus"], "unknown option '--bogus'")
    refused(DISPATCH_BASE + ["--scenario"], "'--scenario' needs a value")
    refused(DISPATCH_BASE + ["extra"], "unexpected argument 'extra'")
    refused(DISPATCH_BASE[:3] + ["--clients", tmp_path / "none.csv", "--insecure"], "cannot open", "none.csv")
    refused(DISPATCH_BASE + ["--robots-file", tmp_path / "none.csv"], "cannot open", "none.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n3,nan\n")
    refused([DISPATCH, "--can", "vcan0", "--clients", bad, "--insecure"], "bad.csv:3", "'y'", "NaN")
    far = tmp_path / "far.csv"
    far.write_text("x,y\n1,2\n600,4\n")  # the bus carries +-500 m
    refused([DISPATCH, "--can", "vcan0", "--clients", far, "--insecure"], "far.csv:3", "bus range")
    dup = tmp_path / "dup.csv"
    dup.write_text("id,x,y,theta,speed\n1,0,0,0,0.2\n1,1,1,0,0.3\n")
    refused(DISPATCH_BASE + ["--robots-file", dup], "dup.csv:3", "duplicate robot id 1")


# ---- fleet keys ----------------------------------------------------------------------------

@pytest.mark.parametrize("base", [[ROBOT, "--can", "vcan0", "--node", "2"], [DISPATCH, "--can", "vcan0", "--clients", CLIENTS]])
def test_no_key_no_start(base, tmp_path):
    """Without a key a robot (and the dispatcher) refuses to start unless told --insecure."""
    refused(base, "no fleet key", "--key-file", "--insecure")
    key = tmp_path / "fleet.key"
    key.write_text("ab" * 32 + "\n")
    refused(base + ["--key-file", key, "--insecure"], "exclude each other")
    refused(base + ["--key-file", tmp_path / "none.key"], "none.key", "cannot open the key file")
    bad = tmp_path / "bad.key"
    bad.write_text("ab" * 20 + "xy" + "ab" * 11 + "\n")
    refused(base + ["--key-file", bad], "bad.key:1:41", "not a fleet key")
    short = tmp_path / "short.key"
    short.write_text("abcd\n")
    refused(base + ["--key-file", short], "short.key:1:5", "not a fleet key")


# ---- tsc-plan and the CSV files ------------------------------------------------------------

PLAN_BASE = [PLAN, "--clients", CLIENTS, "--robots", ROBOTS]


@pytest.mark.parametrize("option, value", [
    ("--method", "nope"), ("--restarts", "0"), ("--restarts", "1e9"), ("--seed", "-1"), ("--seed", "x"),
    ("--max-iter", "0"), ("--max-iter", "x"),
])
def test_plan_refuses_every_bad_option_value(option, value):
    refused(PLAN_BASE + [option, value], option, f'"{value}"')


def test_plan_usage_errors(tmp_path):
    refused([PLAN, "--clients", CLIENTS], "--clients and --robots are required")
    refused([PLAN], "--clients and --robots are required")
    refused(PLAN_BASE + ["--out", tmp_path / "no" / "plan.json"], "cannot write", status=1)
    assert not (tmp_path / "no").exists()


def test_plan_names_an_unknown_option():
    refused(PLAN_BASE + ["--bogus", "1"], "unknown option", "--bogus")


CLIENT_FILES = [
    ("", "empty file"), ("x,y\n", "no clients"), ("x,z\n1,2\n", ":1: bad header"),
    ("x,y\n1,2\n\n3,4\n", ":3: empty line"), ("x,y\n1,2,3\n", ":2: expected 2 fields, got 3"),
    ("x,y\nabc,2\n", ":2: field 'x': not a number"), ("x,y\n1,-inf\n", ":2: field 'y': NaN or infinite"),
    ("x,y\n2e9,2\n", ":2: field 'x': |2e+09| exceeds"), ("x,y,w\n1,2,0\n", ":2: field 'w': weight must be > 0"),
    ("x,y\n1," + "1" * 2000 + "\n", ":2: line longer than 1024 bytes"),
]


@pytest.mark.parametrize("text, why", CLIENT_FILES)
def test_plan_refuses_bad_clients_files_naming_the_line(tmp_path, text, why):
    path = tmp_path / "c.csv"
    path.write_text(text)
    refused([PLAN, "--clients", path, "--robots", ROBOTS], "c.csv", why, status=1)


ROBOT_FILES = [
    ("id,x,y,theta,speed\n", "no robots"), ("id,x,y,speed\n1,0,0,1\n", ":1: bad header"),
    ("id,x,y,theta,speed\n1,0,0,0,0\n", ":2: field 'speed': must be in"),
    ("id,x,y,theta,speed\n1,0,0,nan,1\n", ":2: field 'theta': NaN"),
    ("id,x,y,theta,speed\n-1,0,0,0,1\n", ":2: field 'id': not a non-negative integer"),
    ("id,x,y,theta,speed\n1,0,0,0,1\n1,1,1,0,1\n", ":3: field 'id': duplicate robot id 1"),
]


@pytest.mark.parametrize("text, why", ROBOT_FILES)
def test_plan_refuses_bad_robots_files_naming_the_line(tmp_path, text, why):
    path = tmp_path / "r.csv"
    path.write_text(text)
    refused([PLAN, "--clients", CLIENTS, "--robots", path], "r.csv", why, status=1)


def test_plan_accepts_bom_crlf_and_spaces(tmp_path):
    path = tmp_path / "c.csv"
    path.write_bytes(b"\xef\xbb\xbfx, y ,w\r\n 1 ,\t2, 3\r\n4,5,1\r\n")
    r = run([PLAN, "--clients", path, "--robots", ROBOTS, "--restarts", "2"])
    assert r.returncode == 0, r.stderr


# ---- tsc-can-bridge ----------------------------------------------------------------------

BRIDGE_BASE = [BRIDGE, "--host", "vcan0", "--robot", "vcan1"]


@pytest.mark.parametrize("option, value", [
    ("--seed", "x"), ("--seed", "1.5"), ("--loss", "1.1"), ("--loss-to-robot", "x"), ("--loss-to-host", "-1"),
    ("--dup", "-0.1"), ("--dup-to-robot", "2"), ("--dup-to-host", "nan"), ("--reorder", "2"),
    ("--reorder-to-robot", "-1"), ("--reorder-to-host", "x"), ("--delay-ms", "20000"),
    ("--delay-ms-to-robot", "-1"), ("--delay-ms-to-host", "x"), ("--jitter-ms", "nan"),
    ("--jitter-ms-to-robot", "1e9"), ("--jitter-ms-to-host", "-5"), ("--dup-gap-ms", "inf"),
    ("--reorder-frames", "0"), ("--reorder-frames", "1.5"), ("--reorder-max-ms", "-1"),
    ("--junk-rate", "-5"), ("--junk-rate", "200000"), ("--junk-side", "left"), ("--junk-ours", "3"),
    ("--junk-nodes", "5-2"), ("--junk-nodes", "1-200"), ("--junk-ext", "-1"), ("--junk-rtr", "9"),
    ("--junk-on-ms", "0"), ("--junk-off-ms", "-1"), ("--junk-max-late-ms", "x"), ("--junk-batch-ms", "101"), ("--junk-dump", "0"),
    ("--duration", "-1"), ("--only", "TSC_NOPE"), ("--only", "TSC_POSE,"), ("--only", ""),
])
def test_bridge_refuses_every_bad_option_value(option, value):
    refused(BRIDGE_BASE + [option, value], option, f"'{value}'")


def test_bridge_usage_errors():
    refused([BRIDGE, "--robot", "vcan1"], "--host IFACE and --robot IFACE are required")
    refused([BRIDGE, "--host", "vcan0", "--robot", "vcan0"], "must be two buses")
    refused(BRIDGE_BASE + ["--bogus"], "unknown option '--bogus'")
    refused(BRIDGE_BASE + ["--loss"], "needs a value", "'--loss'")
    refused(BRIDGE_BASE + ["extra"], "unexpected argument 'extra'")
    refused(BRIDGE_BASE + ["--junk-dump", "3"], "--junk-dump needs --junk-rate")


def test_bridge_junk_is_the_same_for_a_seed():
    """--junk-dump replays the generator a run uses: the same frames for a seed, others for another."""
    args = BRIDGE_BASE + ["--junk-rate", "1850", "--junk-dump", "2000"]
    a = run(args + ["--seed", "3"]).stdout
    assert a == run(args + ["--seed", "3"]).stdout and a != run(args + ["--seed", "4"]).stdout
    lines = a.splitlines()
    assert len(lines) == 2000
    ext = sum(len(x.split()[2].split("#")[0]) == 8 for x in lines)
    rtr = sum("#R" in x for x in lines)
    assert 120 < ext < 280 and 50 < rtr < 160, (ext, rtr)  # 10 % and 5 % of 2000


# ---- tsc-send: every signal of every host command ------------------------------------------

def host_commands():
    """(argv with every signal at its minimum, signal, message) for each option tsc-send derives
    from the DBC: one subcommand per HOST message (TSC_CONFIG: per page), the authentication
    frames excepted (--key-file makes those)."""
    from tsc_tools import names, proto
    out = []
    for msg in proto.database().messages:
        if "HOST" not in msg.senders or msg.name.startswith("TSC_AUTH"):
            continue
        sel = next((s for s in msg.signals if s.is_multiplexer), None)
        plain = [s for s in msg.signals if not s.is_multiplexer and not s.multiplexer_ids]
        if msg.name == "TSC_ESTOP":
            out.append((["estop"], plain, msg.name))
            continue
        cmd = names.command_name(msg.name)
        node = ["--node", "1"] if proto.is_per_node(msg) else []
        if sel is None:
            out.append(([cmd] + node, plain, msg.name))
            continue
        for number, page in sel.choices.items():
            sigs = plain + [s for s in msg.signals if s.multiplexer_ids and number in s.multiplexer_ids]
            out.append(([cmd, str(page).lower()] + node, sigs, msg.name))
    cases = []
    for argv, sigs, name in out:
        base = list(argv)
        for s in sigs:
            if s.name in ("Command", "TargetNode"):
                continue
            base += ["--" + names.option_name(s.name), f"{s.minimum:g}"]
        for s in sigs:
            if s.name == "Command":
                continue
            cases.append(pytest.param(base, s.name, name, id=f"{name}.{s.name}"))
    return cases


@pytest.mark.parametrize("base, signal, message", host_commands())
def test_send_refuses_every_signal_out_of_its_range(base, signal, message):
    from tsc_tools import names, proto
    sig = proto.message(message).get_signal_by_name(signal)
    over = sig.maximum + 10 * sig.scale
    if signal == "TargetNode":
        argv = base + ["--node", f"{int(over)}"]
    else:
        opt = "--" + names.option_name(signal)
        i = base.index(opt)
        argv = base[:i + 1] + [f"{over:g}"] + base[i + 2:]
    refused([VENV_BIN / "tsc-send"] + argv, "refused, nothing sent", f"{message}.{signal}: RANGE")


# ---- the other tools ------------------------------------------------------------------------

def test_tools_refuse_bad_option_values():
    refused([VENV_BIN / "tsc-replay", "--speed", "0", "-i", "virtual", "-c", "x", FIXTURE_LOG], "--speed", "must be a finite number > 0")
    refused([VENV_BIN / "tsc-replay", "--id", "xyz", "-i", "virtual", "-c", "x", FIXTURE_LOG], "--id", "'xyz'")
    refused([VENV_BIN / "tsc-replay", "--message", "NOPE", "-i", "virtual", "-c", "x", FIXTURE_LOG], "no message 'NOPE'")
    refused([VENV_BIN / "tsc-replay", "-i", "nope", "-c", "x", FIXTURE_LOG], "invalid choice: 'nope'")
    refused([VENV_BIN / "tsc-log", "decode", FIXTURE_LOG, "--message", "NOPE"], "no message 'NOPE'")
    refused([VENV_BIN / "tsc-log", "record", "--duration", "x", "-i", "virtual", "-c", "x", HOME / "x.log"],
            "--duration", "'x'")
    refused([VENV_BIN / "tsc-monitor", "--duration", "x"], "--duration", "'x'")
    refused([VENV_BIN / "tsc-plot", "--size", "10", FIXTURE_LOG], "--size", "'10'")
    refused([VENV_BIN / "tsc-plot", HOME / "none", "-o", HOME / "p.png"], "no such file or folder")
    refused([VENV_BIN / "tsc-send", "bogus"], "invalid choice: 'bogus'")
    refused([VENV_BIN / "tsc-send", "waypoint", "--node", "1", "--plan-epoch", "1", "--seq", "0", "--x-m", "0",
             "--y-m", "0", "--wait-ack", "x"], "--wait-ack", "'x'")
    refused([VENV_BIN / "tsc-monitor", "--duration", "1"], "cannot open the bus", status=1)  # no interface anywhere


def test_tools_report_an_unwritable_output():
    refused([VENV_BIN / "tsc-log", "record", "-i", "virtual", "-c", "x", "--duration", "0.1", "/proc/nope/x.log"],
            "recording to /proc/nope/x.log failed", status=1)
    refused([VENV_BIN / "tsc-log", "record", "-i", "virtual", "-c", "x", "--duration", "0.1", HOME / "x.weird"],
            "unknown log format", status=1)


@pytest.mark.parametrize("tool", [["tsc-log", "decode"], ["tsc-monitor", "--file"],
                                  ["tsc-replay", "-i", "virtual", "-c", "x"]])
def test_tools_name_a_missing_input_log(tool):
    refused([VENV_BIN / tool[0]] + tool[1:] + [HOME / "none.log"], "none.log")


@pytest.mark.parametrize("tool", [["tsc-log", "decode"], ["tsc-monitor", "--file"], ["tsc-plot"],
                                  ["tsc-replay", "-i", "virtual", "-c", "x", "--fast"]])
def test_tools_name_a_malformed_log_line(tmp_path, tool):
    log = tmp_path / "bad.log"
    log.write_text("(1.0) vcan0 ZZZ#00\n")
    refused([VENV_BIN / tool[0]] + tool[1:] + [log], "bad.log")


@pytest.mark.parametrize("dpi", ["0", "-5"])
def test_plot_refuses_a_bad_dpi(tmp_path, dpi):
    refused([VENV_BIN / "tsc-plot", "--dpi", dpi, FIXTURE_LOG, "-o", tmp_path / "p.png"], "--dpi")


@pytest.mark.parametrize("tool", [["tsc-log", "decode", FIXTURE_LOG, "-o"], ["tsc-plot", FIXTURE_LOG, "-o"]])
def test_tools_name_an_unwritable_output(tool):
    refused([VENV_BIN / tool[0]] + tool[1:] + ["/proc/nope/out"], "/proc/nope/out", status=1)


@pytest.mark.parametrize("argv", [["tsc-monitor", "--duration", "-1", "--file"], ["tsc-monitor", "--window", "0", "--file"],
                                  ["tsc-monitor", "--refresh", "0", "--file"],
                                  ["tsc-replay", "--max-gap", "-1", "-i", "virtual", "-c", "x", "--fast"]])
def test_tools_refuse_negative_times(argv):
    refused([VENV_BIN / argv[0]] + argv[1:] + [FIXTURE_LOG], argv[1])


@pytest.fixture(autouse=True, scope="module")
def fixture_log():
    """The tools' synthetic run (tests/python/runfixture.py) as input, made if missing."""
    if not FIXTURE_LOG.exists():
        subprocess.run([sys.executable, str(ROOT / "tests" / "python" / "runfixture.py"), str(FIXTURE_LOG.parent)], check=True)
    for binary in (ROBOT, DISPATCH, PLAN, BRIDGE):
        assert binary.exists(), f"{binary} is missing: run make all"
    MPL.mkdir(parents=True, exist_ok=True)
    yield
    shutil.rmtree(HOME, ignore_errors=True)
