"""The C codec and cantools agree byte for byte on thousands of random frames and values.

The C side runs through build/tests/codec_cli (tests/proto/codec_cli.c); the Python side
is tsc_tools.proto on cantools. Values stay at least 0.05 LSB away from rounding ties,
where binary32 (C) and binary64 (Python) may legitimately round differently."""
import math
import random
import subprocess

from conftest import build_tool
from tsc_tools import proto

N_PER_MESSAGE = 400


def random_value(rng, sig):
    lo, hi = proto.raw_range(sig)
    roll = rng.random()
    if roll < 0.04:
        return rng.choice([math.nan, math.inf, -math.inf])
    if roll < 0.12:  # just outside the range, by at least a tenth of an LSB
        edge = rng.choice([(lo, -1), (hi, 1)])
        raw = edge[0] + edge[1] * rng.uniform(0.1, 3.0)
    else:
        raw = rng.randint(lo, hi)
        if sig.scale != 1 and rng.random() < 0.7:
            raw += rng.choice([-1, 1]) * rng.uniform(0.05, 0.45)
            raw = min(max(raw, lo), hi)
    value = raw * sig.scale + sig.offset
    return round(value) if sig.scale == 1 and value == int(value) else value


def python_encode(msg, node, values):
    try:
        fid, data = proto.encode(msg.name, dict(zip([s.name for s in msg.signals], values)), node)
        return f"ok {fid:03X} {data.hex().upper()}"
    except proto.ProtoError as err:
        return f"refused {err.reason} {err.signal or '-'}"


def run_c(lines):
    out = subprocess.run([str(build_tool("tests/codec_cli"))], input="\n".join(lines) + "\n",
                         capture_output=True, text=True, check=True).stdout.splitlines()
    assert len(out) == len(lines)
    return out


def test_encode_agrees():
    rng = random.Random(20261213)
    requests, expected = [], []
    for msg in proto.database().messages:
        pages = sorted({p for s in msg.signals for p in (s.multiplexer_ids or [])})
        for _ in range(N_PER_MESSAGE):
            values = [random_value(rng, s) for s in msg.signals]
            if pages and rng.random() < 0.9:
                values[0] = rng.choice(pages)  # mostly valid pages, so page signals get exercised
            node = rng.randint(0, 127) if proto.is_per_node(msg) else 0
            requests.append(f"encode {msg.name} {node} " + " ".join(repr(float(v)) for v in values))
            expected.append(python_encode(msg, node, values))
    got = run_c(requests)
    mismatches = [(r, e, g) for r, e, g in zip(requests, expected, got) if e != g]
    assert not mismatches, mismatches[:5]
    assert sum(e.startswith("ok") for e in expected) > len(expected) // 3


def test_decode_agrees():
    rng = random.Random(7)
    requests, expected = [], []
    msgs = proto.database().messages
    for _ in range(N_PER_MESSAGE * len(msgs)):
        msg = rng.choice(msgs)
        fid = msg.frame_id | (rng.randint(0, 127) if proto.is_per_node(msg) or rng.random() < 0.05 else 0)
        dlc = msg.length if rng.random() < 0.85 else rng.randint(0, 8)
        data = bytes(rng.getrandbits(8) for _ in range(dlc))
        sel = next((s for s in msg.signals if s.is_multiplexer), None)
        if sel is not None and len(data) == msg.length and rng.random() < 0.8:  # mostly a real page
            page = rng.choice(sorted({p for s in msg.signals for p in (s.multiplexer_ids or [])}))
            word = int.from_bytes(data, "little") & ~(((1 << sel.length) - 1) << sel.start)
            data = (word | page << sel.start).to_bytes(len(data), "little")
        requests.append(f"decode {fid:03X} {data.hex().upper() or '-'}")
        try:
            name, node, values = proto.decode(fid, data)
            # signals of other multiplexer pages: the C codec reads them as 0
            expected.append(("ok", name, node, [values.get(s.name, 0.0) for s in proto.message(name).signals]))
        except proto.ProtoError as err:
            expected.append(("refused", err.reason, err.signal or "-"))
    got = run_c(requests)
    decoded = 0
    for req, exp, line in zip(requests, expected, got):
        tok = line.split()
        if exp[0] == "refused":
            assert tok == list(exp), (req, exp, line)
            continue
        decoded += 1
        assert tok[:3] == ["ok", exp[1], str(exp[2])], (req, exp, line)
        msg = proto.message(exp[1])
        for sig, c_text, py in zip(msg.signals, tok[3:], exp[3]):
            # binary32 holds every raw value of these ranges: the raw values must be identical
            c_raw = round((float(c_text) - sig.offset) / sig.scale)
            py_raw = round((py - sig.offset) / sig.scale)
            assert c_raw == py_raw, (req, sig.name, c_text, py)
    assert decoded > len(requests) // 4
