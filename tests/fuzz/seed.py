#!/usr/bin/env python3
"""Writes the seed inputs of the fuzz targets (tests/fuzz/README.md) into a folder per target.

    python3 tests/fuzz/seed.py OUT_DIR

Seeds come from the shared vectors (proto/vectors/tsc_vectors.txt), hand-made Kobuki packets
and small CSV files. Each seed speaks its target's input format (see the comment at the top of
each tests/fuzz/fuzz_*.c). `make fuzz-merge` then minimizes seeds and findings together into
tests/fuzz/corpus/. Python standard library only.
"""
import hashlib
import os
import re
import struct
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
VECTORS = os.path.join(ROOT, "proto", "vectors", "tsc_vectors.txt")

DBC = os.path.join(ROOT, "proto", "tsc.dbc")


def dbc_messages():
    """Message names in tsc_proto_messages[] order: by frame id, as proto/gen_codec.py sorts them."""
    with open(DBC) as f:
        found = re.findall(r"^BO_ (\d+) (\w+):", f.read(), re.MULTILINE)
    return [name for _, name in sorted(found, key=lambda m: int(m[0]))]


MESSAGES = dbc_messages()
FLAG_SEL = {"": 0, "ext": 24, "rtr": 25}  # fuzz_proto: flags = (sel - 23) & 7 for sel >= 24


def vector_frames():
    """(kind, message, id, flags, payload) of every frame in the vectors file."""
    with open(VECTORS) as f:
        for line in f:
            w = line.split()
            if not w or w[0] not in ("ok", "rounds", "decode-refused"):
                continue
            ident = w[2]
            flag = ""
            if ":" in ident:
                flag, ident = ident.split(":")
            payload = b"" if w[3] == "-" else bytes.fromhex(w[3])
            yield w[0], w[1], int(ident, 16), flag, payload


# ---- fuzz_proto: id (LE, top 5 bits flags), dlc, 8 bytes --------------------------------

def proto_seeds():
    for _, _, ident, flag, payload in vector_frames():
        raw = ident | (FLAG_SEL[flag] << 11)
        yield struct.pack("<HB", raw, len(payload)) + payload.ljust(8, b"\0")


# ---- fuzz_node: header, then ops ---------------------------------------------------------

NODE = 3  # header byte 2 gives node 1 + 2 % 127


def node_header(speed_rate=0):
    return bytes([NODE - 1, speed_rate, 0, 0])


def steps(count, flags=0, *extra):
    out = b""
    while count > 0:
        n = min(count, 32)
        out += bytes([6 | ((n - 1) << 3), flags]) + bytes(extra)
        count -= n
    return out


def waypoint(epoch, seq, x_cm2, y_cm2, final=False):
    """x, y in units of 2 cm (signed bytes)."""
    return bytes([1, epoch, seq | (0x80 if final else 0), x_cm2 & 0xFF, y_cm2 & 0xFF])


def heartbeat(counter=0):
    return bytes([4, 0, counter, 2])


def estop(stop, broadcast=False):
    return bytes([3, (1 if stop else 0) | (2 if broadcast else 0)])


def raw(msg_index, payload, who=0, dlc=None):
    """who 0: this node, 1: broadcast."""
    sel = msg_index + (66 if who == 1 else 0)
    d = 0 if dlc is None else 0xC0 + dlc
    return bytes([0, sel, 0, d]) + payload.ljust(8, b"\0")


def node_seeds():
    h = node_header()
    # A plan driven to its end: heartbeat each 10 steps keeps the watchdog fed.
    run = h + steps(1) + heartbeat() + steps(1)
    for seq, (x, y) in enumerate([(10, 0), (10, 10), (0, 10), (0, 0)]):
        run += waypoint(7, seq, x, y, final=seq == 3)
    for k in range(60):
        run += heartbeat(k) + steps(10)
    yield run
    # Estop latch and release, broadcast and addressed.
    yield (h + steps(2) + waypoint(1, 0, 25, 0) + steps(20) + estop(True) + steps(5) +
           waypoint(1, 1, 0, 25) + steps(3) + estop(False) + steps(3) + estop(True, True) +
           steps(2) + estop(False, True) + waypoint(1, 1, 0, 25) + steps(50))
    # Watchdog: armed, then starved by a 2.5 s gap; a heartbeat brings IDLE back.
    yield (h + steps(1) + heartbeat() + waypoint(2, 0, 50, 50) + steps(30) + steps(1, 0x08, 250) +
           steps(5) + heartbeat(1) + steps(5))
    # Base lost (no samples), a base event, encoder glitches, no gyro, health figures.
    yield (h + steps(2) + waypoint(3, 0, 40, -40, True) + steps(20, 0x01) + steps(10) +
           steps(5, 0x02) + steps(3, 0x10, 0x00, 0x40, 0x00, 0xC0) + steps(20, 0x04) +
           steps(1, 0x20, 9, 200, 2, 5, 0, 0, 0, 100, 0, 0, 0, 7, 0, 0, 0) + steps(10))
    # A newer epoch replaces the queue; duplicates, gaps and stale epochs are refused.
    yield (h + steps(2) + waypoint(4, 0, 30, 0) + waypoint(4, 1, 30, 30) + waypoint(4, 1, 30, 30) +
           waypoint(4, 3, 0, 0) + steps(40) + waypoint(5, 0, -30, 0) + waypoint(4, 2, 9, 9) +
           waypoint(5, 1, -30, -30, True) + steps(32) + steps(32) + steps(32) + steps(32))
    # More frames than one step reads (TSC_NODE_RX_MAX = 16).
    flood = h + steps(2)
    for k in range(20):
        flood += waypoint(6, k, k, -k)
    yield flood + steps(64)
    # Every vector frame, addressed to this node where it is per-node, one step each.
    every = h + steps(2) + heartbeat()
    for _, name, ident, flag, payload in vector_frames():
        if name == "-" or flag:
            continue
        every += raw(MESSAGES.index(name), payload, dlc=len(payload)) + steps(1)
    yield every
    # Pose fixes and configuration pages (structured ops), then a plan.
    yield (h + steps(2) + bytes([5, 3, 20, 20, 40]) + bytes([5, 0, 0xF0, 0x10, 0, 128]) + steps(2) +
           bytes([2, 0x00, 60, 100, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0]) +
           bytes([2, 0x01, 128, 64, 0, 128, 50, 8, 0, 0, 0, 0, 0, 0]) +
           bytes([2, 0x02, 0, 0, 0, 0, 0, 0, 128, 10, 40, 0, 0, 0]) +
           bytes([2, 0x03, 0, 0, 0, 0, 0, 0, 0, 0, 0, 20, 45, 110]) + steps(3) +
           waypoint(8, 0, 20, 5, True) + steps(32) + steps(32))
    # Unicycle profile at 1000 Hz and at 10 Hz.
    for b in (0x1C | 0x40, 0x15):
        yield (node_header(b) + steps(2) + waypoint(9, 0, 15, 15) + waypoint(9, 1, -15, 15, True) +
               steps(32) + steps(32) + steps(32) + steps(32))


# ---- fuzz_kobuki: mode, 4 seed bytes, stream ---------------------------------------------

def kobuki_packet(subpayloads):
    payload = b"".join(bytes([i, len(d)]) + d for i, d in subpayloads)
    body = bytes([len(payload)]) + payload
    cs = 0
    for b in body:
        cs ^= b
    return b"\xAA\x55" + body + bytes([cs])


def core_sensors(t_ms, left, right, bumper=0):
    return (1, struct.pack("<HBBBHHbbBBBB", t_ms, bumper, 0, 0, left, right, 0, 0, 0, 0, 160, 0))


def inertia(angle_cdeg, rate):
    return (4, struct.pack("<hhBBB", angle_cdeg, rate, 0, 0, 0))


def base_control(speed, radius):
    return (1, struct.pack("<hh", speed, radius))


def real_stream(k):
    """A real Kobuki's 50 Hz packet: seven sub-payloads, 2 or 3 raw gyro samples."""
    n = 2 + k % 2
    gyro = bytes([k & 0xFF, 3 * n]) + b"".join(struct.pack("<hhh", k, -k, 1143 + k) for _ in range(n))
    return kobuki_packet([core_sensors(20 * k, 100 * k, 120 * k), (3, b"\0\1\4"),
                          inertia(500 * k - 9000, 30), (5, struct.pack("<HHH", 1800, 1830, 1785)),
                          (6, b"\x0C\x0E"), (13, gyro), (16, struct.pack("<HHHHH", 3, 4095, 2048, 1, 0) + bytes(6))])


def versions_packet():
    """The answer to Request Extra: hardware, firmware, unique id; then Controller Info."""
    return (kobuki_packet([(10, struct.pack("<I", 0x010004)), (11, struct.pack("<I", 0x010200)),
                           (19, struct.pack("<III", 0x12345678, 0x9ABCDEF0, 0x0BADF00D))]) +
            kobuki_packet([(21, struct.pack("<BIII", 0, 100000, 100, 2000))]))


def kobuki_seeds():
    fb = [kobuki_packet([core_sensors(20 * k, 100 * k, 120 * k), inertia(500 * k - 9000, 30)])
          for k in range(6)]
    good = b"".join(fb)
    for seed in (b"\1\0\0\0", b"\x55\x55\x55\x55"):
        yield b"\0" + seed + good                                           # clean stream
        yield b"\0" + seed + b"\x13\xAA\x00\xAA\x55\x02" + good + b"\xAA\x55"  # garbage, false starts
        yield b"\0" + seed + fb[0][:-1] + b"\x00" + fb[1] + fb[2][:9] + fb[3]  # bad checksum, cut
        yield b"\0" + seed + kobuki_packet([(6, b"\1\2\3"), core_sensors(1, 2, 3, bumper=1)])
        yield b"\0" + seed + kobuki_packet([(1, bytes(15)), (1, bytes(14)), (4, bytes(8))])
        yield b"\0" + seed + b"\xAA\x55\xFF" + good                         # header claiming 255
        yield b"\0" + seed + kobuki_packet([(1, bytes(5))])[:-2] + good      # malformed tiling
        cmd = b"".join(kobuki_packet([base_control(s, r)]) for s, r in
                       ((200, 0), (-100, 1), (150, -300), (0, 0), (32767, -32768)))
        yield b"\1" + seed + cmd
        yield b"\1" + seed + b"\xAA\xAA\x55" + cmd[:7] + kobuki_packet([(9, b"\0\0"), base_control(1, 2)]) + cmd
        yield b"\0" + seed + b"".join(real_stream(k) for k in range(6)) + versions_packet()
        yield b"\0" + seed + real_stream(1)[:50] + real_stream(2) + b"\xAA\x55\x53" + real_stream(3)
        yield b"\1" + seed + kobuki_packet([(9, b"\x0B\0")]) + kobuki_packet([(14, b"\0")]) + cmd[:10]


# ---- fuzz_csv: mode, 4 seed bytes, text ----------------------------------------------------

CLIENTS = [
    b"x,y\n0,0\n1.5,-2\n3e2,4E-1\n",
    b"x,y,w\n0.5,0.5,1\n1,1,2.5\n",
    b"\xEF\xBB\xBFx,y\r\n 1 ,\t2\r\n3,4",
    b"x,y\n1,2\n\n3,4\n",
    b"x,y\nnan,1\n",
    b"x,y\ninf,1\n",
    b"x,y\n1e400,1\n",
    b"x,y\n2e9,1\n",
    b"x,y,w\n1,1,0\n",
    b"x,y\n1,2,3\n",
    b"x,y\n1\n",
    b"x,y\n1,\n",
    b"x,y\n0x10,1\n",
    b"y,x\n1,1\n",
    b"x,y\n",
    b"",
    b"x,y\n" + b"1" * 1100 + b",2\n",
]
ROBOTS = [
    b"id,x,y,theta,speed\n1,0,0,0,0.2\n2,1,1,1.57,0.5\n",
    b"id,x,y,theta,speed\r\n7 , 1 , 2 , -3.14 , 1e-6\r\n8,1,1,0,1000",
    b"id,x,y,theta,speed\n1,0,0,0,0.2\n1,1,1,0,0.2\n",
    b"id,x,y,theta,speed\n4294967295,0,0,0,1\n",
    b"id,x,y,theta,speed\n4294967296,0,0,0,1\n",
    b"id,x,y,theta,speed\n-1,0,0,0,1\n",
    b"id,x,y,theta,speed\n1,0,0,0,0\n",
    b"id,x,y,theta,speed\n1,0,0,0,1001\n",
    b"id,x,y,theta,speed\n1,0,0,nan,1\n",
    b"id,x,y,theta\n1,0,0,0\n",
    b"id,x,y,theta,speed\n",
]


def csv_seeds():
    for text in CLIENTS:
        yield b"\0\x11\x22\x33\x44" + text
    yield b"\x06\x01\0\0\0" + CLIENTS[4]  # short error buffer
    for text in ROBOTS:
        yield b"\1\x11\x22\x33\x44" + text
    yield b"\x03\x05\0\0\0" + ROBOTS[2]


def main():
    out = sys.argv[1]
    for target, seeds in (("fuzz_proto", proto_seeds), ("fuzz_node", node_seeds),
                          ("fuzz_kobuki", kobuki_seeds), ("fuzz_csv", csv_seeds)):
        d = os.path.join(out, target)
        os.makedirs(d, exist_ok=True)
        n = 0
        for s in seeds():
            name = "seed-" + hashlib.sha1(s).hexdigest()[:16]
            with open(os.path.join(d, name), "wb") as f:
                f.write(s)
            n += 1
        print(f"{target}: {n} seeds in {d}")


if __name__ == "__main__":
    main()
