"""The fleet bus codec in Python: cantools on proto/tsc.dbc, with the bus rules on top.

cantools does the bit packing and scaling. This module adds what the bus rules demand and
cantools alone does not check: per-node frame ids ((function << 7) | node), finite values,
every signal inside its DBC range on encode *and* decode, exact DLCs, known multiplexer
pages. Refusals raise ProtoError naming the message and the signal, with the same reason
names as the C codec (proto/tsc_codec.h): ID, FORMAT, DLC, NAN, RANGE, MUX, ARG.
"""

import math
import os
from functools import lru_cache
from pathlib import Path

import cantools

NODE_BITS = 7
NODE_MASK = (1 << NODE_BITS) - 1
DBC_PATH = Path(os.environ.get("TSC_DBC", Path(__file__).resolve().parents[2] / "proto" / "tsc.dbc"))


class ProtoError(ValueError):
    """A frame or a value the bus rules refuse."""

    def __init__(self, reason, message=None, signal=None, detail=""):
        self.reason, self.message, self.signal = reason, message, signal
        where = ".".join(x for x in (message, signal) if x) or "frame"
        super().__init__(f"{where}: {reason}{': ' + detail if detail else ''}")


@lru_cache(maxsize=None)
def database(path=None):
    """The DBC loaded strictly (cached)."""
    return cantools.database.load_file(str(path or DBC_PATH), strict=True, sort_signals=None)


def is_per_node(msg):
    attr = msg.dbc.attributes.get("TSC_PerNode") if msg.dbc else None
    return bool(attr and attr.value)


def message(name):
    return database().get_message_by_name(name)


@lru_cache(maxsize=4096)  # every 11-bit id, standard or not: decoding is on every tool's hot path
def find(frame_id, is_extended=False, is_remote=False):
    """(message, node) for a received frame id, or (None, None) if no message matches."""
    if is_extended or is_remote or frame_id > 0x7FF:
        return None, None
    for msg in database().messages:
        if is_per_node(msg) and frame_id & ~NODE_MASK == msg.frame_id:
            return msg, frame_id & NODE_MASK
        if not is_per_node(msg) and frame_id == msg.frame_id:
            return msg, 0
    return None, None


def frame_id(msg, node=0):
    if is_per_node(msg):
        if not 0 <= node <= NODE_MASK:
            raise ProtoError("ARG", msg.name, None, f"node id {node} outside 0..{NODE_MASK}")
        return msg.frame_id | node
    if node:
        raise ProtoError("ARG", msg.name, None, "broadcast message takes no node id")
    return msg.frame_id


def raw_range(sig):
    lo = round((sig.minimum - sig.offset) / sig.scale)
    hi = round((sig.maximum - sig.offset) / sig.scale)
    return lo, hi


def _page_signals(msg, page):
    """Signals present on this multiplexer page (all of them for plain messages)."""
    return [s for s in msg.signals if not s.multiplexer_ids or page in s.multiplexer_ids]


def _selector(msg):
    return next((s for s in msg.signals if s.is_multiplexer), None)


def _pages(msg):
    return {p for s in msg.signals for p in (s.multiplexer_ids or [])}


def encode(name, values, node=0):
    """(frame_id, payload bytes) for message `name` with physical `values` (dict by DBC name)."""
    msg = message(name)
    fid = frame_id(msg, node)
    sel = _selector(msg)
    page = None
    if sel is not None:
        page = values.get(sel.name)
        _check_physical(msg, sel, page)
        if page not in _pages(msg):
            raise ProtoError("MUX", msg.name, sel.name, f"no page {page}")
    wanted = _page_signals(msg, page)
    for sig in wanted:
        _check_physical(msg, sig, values.get(sig.name))
    data = msg.encode({s.name: values[s.name] for s in wanted}, scaling=True, strict=True)
    return fid, bytes(data)


def _check_physical(msg, sig, value):
    if value is None:
        raise ProtoError("ARG", msg.name, sig.name, "missing")
    if isinstance(value, float) and not math.isfinite(value):
        raise ProtoError("NAN", msg.name, sig.name, repr(value))
    if not sig.minimum <= value <= sig.maximum:
        raise ProtoError("RANGE", msg.name, sig.name, f"{value} outside [{sig.minimum}, {sig.maximum}]")


def decode(fid, data, is_extended=False, is_remote=False, expect=None):
    """(message name, node, {signal: physical value}) of a received frame.

    Numbers only (no choice names). `expect` pins the message name, so that a frame of
    another message reads as ID, as the C codec's typed unpack does."""
    if is_extended or is_remote:
        raise ProtoError("FORMAT", expect, None, "extended or remote frame")
    msg, node = find(fid)
    if msg is None or (expect is not None and msg.name != expect):
        raise ProtoError("ID", expect, None, f"0x{fid:03X}")
    data = bytes(data)
    if len(data) != msg.length:
        raise ProtoError("DLC", msg.name, None, f"{len(data)} bytes, expected {msg.length}")
    sel = _selector(msg)
    page = None
    if sel is not None:  # cantools refuses unknown pages itself, but without naming the rule
        page = (int.from_bytes(data, "little") >> sel.start) & ((1 << sel.length) - 1)
        _check_raw(msg, sel, page)
        if page not in _pages(msg):
            raise ProtoError("MUX", msg.name, sel.name, f"no page {page}")
    raw = msg.decode(data, decode_choices=False, scaling=False, allow_truncated=False, allow_excess=False)
    for sig in _page_signals(msg, page):
        _check_raw(msg, sig, raw[sig.name])
    phys = msg.decode(data, decode_choices=False, scaling=True, allow_truncated=False, allow_excess=False)
    return msg.name, node, dict(phys)


def _check_raw(msg, sig, raw):
    lo, hi = raw_range(sig)
    if not lo <= raw <= hi:
        raise ProtoError("RANGE", msg.name, sig.name, f"raw {raw} outside [{lo}, {hi}]")
