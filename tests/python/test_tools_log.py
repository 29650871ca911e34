"""tsc-log: record on python-can's virtual bus in all three formats, read back, decode to CSV."""
import csv
import io
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import uuid
from pathlib import Path

import can
import pytest

from tsc_tools import log, proto

ROOT = Path(__file__).resolve().parents[2]
FORMATS = [".log", ".asc", ".blf"]


def channel():
    """A fresh virtual channel; no trailing digits (BLF numbers channels by them)."""
    return f"log-{uuid.uuid4().hex}-bus"


def bus(channel, **kw):
    return can.Bus(interface="virtual", channel=channel, ignore_config=True, **kw)


def frames():
    """Fleet frames plus the odd ones a log must keep: unknown, extended, remote, empty."""
    out = []
    for i in range(20):
        fid, data = proto.encode("TSC_POSE", {"X_m": 0.01 * i, "Y_m": -1.5, "Theta_rad": 0.25, "Counter": i}, 1 + i % 3)
        out.append(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
    out += [
        can.Message(arbitration_id=0x7AA, data=b"\x01\x02\x03", is_extended_id=False),
        can.Message(arbitration_id=0x1ABCDE, data=b"\xFF", is_extended_id=True),
        can.Message(arbitration_id=0x123, is_remote_frame=True, dlc=2, is_extended_id=False),
        can.Message(arbitration_id=0x080, data=b"", is_extended_id=False),
    ]
    return out


def same_frames(got, sent, remote_dlc=True):
    """Same ids, flags, DLCs and payloads in the same order, and the same relative timing."""
    assert len(got) == len(sent)
    for g, s in zip(got, sent):
        assert (g.arbitration_id, g.is_extended_id, g.is_remote_frame) == \
               (s.arbitration_id, s.is_extended_id, s.is_remote_frame)
        if not s.is_remote_frame:
            assert (g.dlc, bytes(g.data)) == (s.dlc, bytes(s.data))
        elif remote_dlc:
            assert g.dlc == s.dlc
    for g, s in zip(got, sent):
        assert g.timestamp - got[0].timestamp == pytest.approx(s.timestamp - sent[0].timestamp, abs=2e-6)


@pytest.mark.parametrize("suffix", FORMATS)
def test_record_round_trip(tmp_path, suffix):
    name = channel()
    path = tmp_path / f"rec{suffix}"
    stop = threading.Event()
    with bus(name) as rx, bus(name, receive_own_messages=True) as tx:
        result = {}
        recorder = threading.Thread(target=lambda: result.setdefault("n", log.record(rx, path, stop=stop)))
        recorder.start()
        time.sleep(0.05)  # the Notifier is listening
        sent = []
        for msg in frames():
            tx.send(msg)
            sent.append(tx.recv(1.0))  # own copy: carries the timestamp the recorder saw
            time.sleep(0.002)
        time.sleep(0.2)  # the Notifier has taken them all off the bus
        stop.set()
        recorder.join(5)
    assert not recorder.is_alive() and result["n"] == len(sent)
    # python-can's candump writer drops a remote frame's DLC ("123#R"); the others keep it.
    same_frames(list(log.read(path)), sent, remote_dlc=suffix != ".log")


def test_record_stops_after_duration(tmp_path):
    with bus(channel()) as rx:
        start = time.monotonic()
        assert log.record(rx, tmp_path / "empty.log", duration_s=0.3) == 0
        assert 0.25 < time.monotonic() - start < 3


def test_a_writer_error_ends_the_recording_and_is_raised(tmp_path):
    name = f"log-{uuid.uuid4().hex}-99999"  # BLF cannot store channel number 100000
    with bus(name) as rx, bus(name) as tx:
        threading.Timer(0.1, lambda: tx.send(can.Message(arbitration_id=0x401, data=bytes(8)))).start()
        start = time.monotonic()
        with pytest.raises(Exception, match="65535"):
            log.record(rx, tmp_path / "bad.blf", duration_s=30)
        assert time.monotonic() - start < 5


def dump_line(t, name, values, node=0):
    fid, data = proto.encode(name, values, node)
    return f"({t:.6f}) vcan0 {fid:03X}#{data.hex().upper()}"


STATUS = {"State": 2, "Saturated": 1, "Detour": 0, "BaseFault": 0, "CanErrorPassive": 0, "Seq": 4, "Final": 0,
          "QueueDepth": 1, "Avoiding": 0, "Blocked": 0, "Alpha_rad": -0.107, "Rho_m": 1.25,
          "Radius_m": 0.18}
# can-utils `candump -L` lines (no direction suffix), as a Linux box records them.
CANDUMP = "\n".join([
    dump_line(1700000000.0, "TSC_POSE", {"X_m": 1.0, "Y_m": -0.004, "Theta_rad": 0.0076, "Counter": 0}, 1),
    dump_line(1700000000.1, "TSC_STATUS", STATUS, 2),
    "(1700000000.150000) vcan0 382#0102",
    "(1700000000.200000) vcan0 7AA#DEAD",
    dump_line(1700000000.3, "TSC_CONFIG", {"Page": 1, "P": 0.7, "Q": 2.0, "K_1_s": 1.0}, 0),
    "(1700000000.400000) vcan0 12345678#00",
]) + "\n"


def test_candump_text_decodes_to_csv(tmp_path):
    path = tmp_path / "dump.txt"  # any suffix that is not a python-can format reads as candump -L
    path.write_text(CANDUMP)
    out = io.StringIO()
    assert log.write_csv(log.read(path), out) == 6
    rows = list(csv.DictReader(io.StringIO(out.getvalue())))
    assert list(rows[0]) == ["t_s", "id", "dlc", "data", "message", "node", "error", "signals"]
    pose = rows[0]
    assert (pose["t_s"], pose["id"], pose["dlc"], pose["message"], pose["node"], pose["error"]) == \
           ("1700000000.000000", "0x401", "8", "TSC_POSE", "1", "")
    assert pose["signals"] == "X_m=1.000 Y_m=-0.004 Theta_rad=0.0076 Counter=0"
    status = dict(kv.split("=") for kv in rows[1]["signals"].split())
    assert (rows[1]["node"], status["State"], status["Alpha_rad"], status["Rho_m"]) == ("2", "2", "-0.1070", "1.250")
    assert rows[2]["error"] == "TSC_STATUS: DLC: 2 bytes, expected 8" and rows[2]["signals"] == ""
    assert (rows[3]["message"], rows[3]["error"], rows[3]["data"]) == ("", "no DBC message", "DEAD")
    config = dict(kv.split("=") for kv in rows[4]["signals"].split())
    assert config == {"Page": "1", "P": "0.7000", "Q": "2.000", "K_1_s": "1.000"}
    assert (rows[4]["node"], rows[5]["id"], rows[5]["error"]) == ("0", "0x12345678", "no DBC message")


def test_csv_one_column_per_signal_with_choices(tmp_path):
    path = tmp_path / "dump.log"
    path.write_text(CANDUMP)
    out = io.StringIO()
    assert log.write_csv(log.read(path), out, message="TSC_STATUS", choices=True, relative=True) == 2
    rows = list(csv.DictReader(io.StringIO(out.getvalue())))
    sigs = [s.name for s in proto.message("TSC_STATUS").signals]
    assert list(rows[0]) == log.FIXED + sigs
    assert (rows[0]["t_s"], rows[0]["State"], rows[0]["Saturated"], rows[0]["Alpha_rad"]) == \
           ("0.000000", "TRACKING", "1", "-0.1070")
    assert rows[1]["t_s"] == "0.050000" and rows[1]["error"].startswith("TSC_STATUS: DLC") and rows[1]["State"] == ""


@pytest.mark.parametrize("suffix", FORMATS)
def test_cli_decodes_every_format(tmp_path, suffix, capsys):
    path = tmp_path / f"x{suffix}"
    sent = list(can.CanutilsLogReader(io.StringIO(CANDUMP)))
    with can.Logger(str(path)) as writer:
        for msg in sent:
            writer.on_message_received(msg)
    out = tmp_path / "x.csv"
    assert log.main(["decode", str(path), "-o", str(out)]) == 0
    rows = list(csv.DictReader(open(out, newline="")))
    assert [r["message"] for r in rows] == ["TSC_POSE", "TSC_STATUS", "TSC_STATUS", "", "TSC_CONFIG", ""]
    assert rows[0]["signals"].startswith("X_m=1.000 ")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_a_blf_recording_cleanly(tmp_path, signum):
    """The CLI in a child process records a virtual bus fed from its own thread; SIGTERM and
    Ctrl-C must both leave a complete BLF (python-can's own can.logger leaves it empty on
    SIGTERM)."""
    path = tmp_path / "term.blf"
    child = textwrap.dedent(f"""
        import sys, threading, time, can
        from tsc_tools import log
        def feed():
            with can.Bus(interface="virtual", channel="term", ignore_config=True) as tx:
                for i in range(50):
                    tx.send(can.Message(arbitration_id=0x401, data=bytes(8), is_extended_id=False))
                    time.sleep(0.002)
                print("fed", flush=True)
        threading.Timer(0.3, feed).start()
        sys.exit(log.main(["record", "-i", "virtual", "-c", "term", {str(path)!r}]))
    """)
    env = dict(os.environ, HOME=str(tmp_path))
    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        env.pop(var, None)
    proc = subprocess.Popen([sys.executable, "-c", child], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "fed"
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=10)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "50 frames" in err
    got = list(log.read(path))
    assert len(got) == 50 and all(m.arbitration_id == 0x401 for m in got)
