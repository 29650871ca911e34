"""The scripted host of the SIL tests on vcan: the paths and bus they share, a python-can host
whose heartbeat runs in the kernel and whose received frames are decoded only when asked for,
and the robots' trajectory files read back. Used by test_sil_fleet, test_sil_safety,
test_sil_robot and test_tools_sil.
"""
import bisect
import csv
import os
import threading
import time
from pathlib import Path

import can

from tsc_tools import proto

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "build" / "firmware" / "tsc-robot-sil"
OUT = Path(os.environ.get("TSC_SIL_OUT", ROOT / "out" / "test-sil"))
CHANNEL = os.environ.get("TSC_CAN", "vcan0")
SPEEDUP = 4.0
EPOCH = 1


def wait_for(what, timeout_s, poll_s=0.05):
    """what()'s first true value within timeout_s, polled every poll_s; else its last value."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        got = what()
        if got:
            return got
        time.sleep(poll_s)
    return what()


class Host:
    """The scripted host. The heartbeat runs in the kernel (python-can send_periodic on the
    socketcan interface uses the broadcast manager), so it keeps its rate however slow this
    Python process is under emulation; the receive thread only stores frames, binned by
    message (the id without its node bits), and a message's frames are decoded only when it
    is asked for: decoding all of them (about 300 frames/s from four robots at speed-up 4)
    starved the robots and the receive thread of the emulated guest's CPU."""

    def __init__(self, bus):
        self.bus = bus
        self.raw = []  # (wall time, can.Message), not yet binned
        self.pending = {}  # message frame id -> [(wall time, can.Message)] not yet decoded
        self.decoded = {}  # (name, node) -> [(wall time, values)]
        self.refused = []
        self.lock = threading.Lock()
        self.stop = threading.Event()
        fid, data = proto.encode("TSC_HOST_HEARTBEAT", dict(PlanEpoch=EPOCH, Counter=0, HostState=2, GoneNode=0, Insecure=0))
        period = proto.message("TSC_HOST_HEARTBEAT").cycle_time / 1000.0 / SPEEDUP
        self.heartbeat = bus.send_periodic(can.Message(arbitration_id=fid, data=data, is_extended_id=False), period)
        self.thread = threading.Thread(target=self._receive, daemon=True)
        self.thread.start()

    def _receive(self):
        while not self.stop.is_set():
            msg = self.bus.recv(0.05)
            if msg is not None and not msg.is_error_frame:
                with self.lock:
                    self.raw.append((time.monotonic(), msg))

    def _decode_new(self, name=None):
        """Decodes what arrived of message `name` (of every message when None)."""
        with self.lock:
            fresh, self.raw = self.raw, []
        for t, msg in fresh:
            self.pending.setdefault(msg.arbitration_id & ~proto.NODE_MASK, []).append((t, msg))
        bins = list(self.pending) if name is None else [proto.message(name).frame_id]
        for b in bins:
            for t, msg in self.pending.pop(b, []):
                try:
                    got, node, values = proto.decode(msg.arbitration_id, msg.data, msg.is_extended_id,
                                                     msg.is_remote_frame)
                except proto.ProtoError as err:
                    self.refused.append((msg, str(err)))
                    continue
                self.decoded.setdefault((got, node), []).append((t, values))

    def send(self, name, values, node=0):
        fid, data = proto.encode(name, values, node)
        self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))

    def seen(self, name, node=None, since=0.0):
        """[(wall time, values)] of message `name` (from `node`) received at `since` or later,
        in time order. Each list is already in arrival order: only its tail is copied."""
        self._decode_new(name)
        keys = [k for k in self.decoded if k[0] == name and (node is None or k[1] == node)]
        tails = [rows[bisect.bisect_left(rows, since, key=lambda tv: tv[0]):] for rows in map(self.decoded.get, keys)]
        return tails[0] if len(tails) == 1 else sorted((tv for tail in tails for tv in tail), key=lambda tv: tv[0])

    wait_for = staticmethod(wait_for)

    def close(self):
        self.heartbeat.stop()
        self.stop.set()
        self.thread.join(2.0)
        self._decode_new()


def read_traj(path):
    with open(path) as f:
        return [dict(t=float(r["t"]), x=float(r["x"]), y=float(r["y"]), state=r["state"])
                for r in csv.DictReader(f)]
