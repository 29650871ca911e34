"""The fleet bus codec in Python: cantools on proto/tsc.dbc, with the bus rules on top.

cantools does the bit packing and scaling. This module adds what the bus rules demand and
cantools alone does not check: per-node frame ids ((function << 7) | node), finite values,
every signal inside its DBC range on encode *and* decode, exact DLCs, known multiplexer
pages. Refusals raise ProtoError naming the message and the signal, with the same reason
names as the C codec (proto/tsc_codec.h): ID, FORMAT, DLC, NAN, RANGE, MUX, ARG.

The DBC is the package's own `tsc.dbc` (a link to proto/tsc.dbc in the repository, the file
itself in a wheel), unless the TSC_DBC environment variable names another; use_dbc() (the
tools' --dbc PATH) overrides both.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from functools import lru_cache
from importlib.resources import files
from pathlib import Path
from typing import cast

import cantools
from cantools.database.can import Database, Message, Signal

NODE_BITS = 7
NODE_MASK = (1 << NODE_BITS) - 1
# The packaged DBC; a plain file wherever the package is installed (pip never zips it).
PACKAGED_DBC = Path(str(files("tsc_tools") / "tsc.dbc"))
DBC_PATH = Path(os.environ["TSC_DBC"]) if os.environ.get("TSC_DBC") else PACKAGED_DBC

# Physical signal values by DBC signal name (numbers only: no choice names).
Values = dict[str, float]


class ProtoError(ValueError):
    """A frame or a value the bus rules refuse."""

    def __init__(self, reason: str, message: str | None = None, signal: str | None = None, detail: str = "") -> None:
        self.reason, self.message, self.signal = reason, message, signal
        where = ".".join(x for x in (message, signal) if x) or "frame"
        super().__init__(f"{where}: {reason}{': ' + detail if detail else ''}")


_active: Path | None = None  # use_dbc()'s choice, over DBC_PATH


def dbc_path() -> Path:
    """The DBC the codec reads: use_dbc()'s, else TSC_DBC's, else the packaged one."""
    return _active or DBC_PATH


def use_dbc(path: str | Path | None) -> Database:
    """Read the wire description from `path` from now on (the tools' --dbc); None: back to
    TSC_DBC's or the packaged one. Loads it at once, so a missing or malformed file raises
    here (OSError, cantools' errors), and the codec keeps the DBC it had."""
    global _active
    chosen = Path(path) if path else None
    db = _load(chosen or DBC_PATH)
    _active = chosen
    find.cache_clear()
    return db


def database(path: str | Path | None = None) -> Database:
    """The DBC loaded strictly (cached): `path`, else dbc_path()."""
    return _load(Path(path) if path else dbc_path())


@lru_cache(maxsize=None)
def _load(path: Path) -> Database:
    db = cantools.database.load_file(str(path), strict=True, sort_signals=None)
    if not isinstance(db, Database):
        raise ProtoError("FORMAT", None, None, f"{path}: not a CAN database")
    return db


def is_per_node(msg: Message) -> bool:
    attr = msg.dbc.attributes.get("TSC_PerNode") if msg.dbc else None
    return bool(attr and attr.value)


def message(name: str) -> Message:
    """The DBC message `name`; KeyError if there is none."""
    return database().get_message_by_name(name)


@lru_cache(maxsize=4096)  # every 11-bit id, standard or not: decoding is on every tool's hot path
def find(frame_id: int, is_extended: bool = False, is_remote: bool = False) -> tuple[Message | None, int | None]:
    """(message, node) for a received frame id, or (None, None) if no message matches."""
    if is_extended or is_remote or frame_id > 0x7FF:
        return None, None
    for msg in database().messages:
        if is_per_node(msg) and frame_id & ~NODE_MASK == msg.frame_id:
            return msg, frame_id & NODE_MASK
        if not is_per_node(msg) and frame_id == msg.frame_id:
            return msg, 0
    return None, None


def frame_id(msg: Message, node: int = 0) -> int:
    if is_per_node(msg):
        if not 0 <= node <= NODE_MASK:
            raise ProtoError("ARG", msg.name, None, f"node id {node} outside 0..{NODE_MASK}")
        return msg.frame_id | node
    if node:
        raise ProtoError("ARG", msg.name, None, "broadcast message takes no node id")
    return msg.frame_id


def limits(sig: Signal) -> tuple[float, float]:
    """The physical [minimum, maximum] of a signal (every signal of the DBC has one)."""
    if sig.minimum is None or sig.maximum is None:
        raise ProtoError("ARG", None, sig.name, "no range in the DBC")
    return sig.minimum, sig.maximum


def raw_range(sig: Signal) -> tuple[int, int]:
    lo, hi = limits(sig)
    return round((lo - sig.offset) / sig.scale), round((hi - sig.offset) / sig.scale)


def _page_signals(msg: Message, page: float | None) -> list[Signal]:
    """Signals present on this multiplexer page (all of them for plain messages)."""
    return [s for s in msg.signals if not s.multiplexer_ids or page in s.multiplexer_ids]


def _selector(msg: Message) -> Signal | None:
    return next((s for s in msg.signals if s.is_multiplexer), None)


def _pages(msg: Message) -> set[int]:
    return {p for s in msg.signals for p in (s.multiplexer_ids or [])}


def encode(name: str, values: Mapping[str, float], node: int = 0) -> tuple[int, bytes]:
    """(frame_id, payload bytes) for message `name` with physical `values` (dict by DBC name)."""
    msg = message(name)
    fid = frame_id(msg, node)
    sel = _selector(msg)
    page: float | None = None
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


def _check_physical(msg: Message, sig: Signal, value: float | None) -> None:
    if value is None:
        raise ProtoError("ARG", msg.name, sig.name, "missing")
    if isinstance(value, float) and not math.isfinite(value):
        raise ProtoError("NAN", msg.name, sig.name, repr(value))
    lo, hi = limits(sig)
    if not lo <= value <= hi:
        raise ProtoError("RANGE", msg.name, sig.name, f"{value} outside [{sig.minimum}, {sig.maximum}]")


def decode(
    fid: int, data: bytes | bytearray, is_extended: bool = False, is_remote: bool = False, expect: str | None = None
) -> tuple[str, int, Values]:
    """(message name, node, {signal: physical value}) of a received frame.

    Numbers only (no choice names). `expect` pins the message name, so that a frame of
    another message reads as ID, as the C codec's typed unpack does."""
    if is_extended or is_remote:
        raise ProtoError("FORMAT", expect, None, "extended or remote frame")
    msg, node = find(fid)
    if msg is None or node is None or (expect is not None and msg.name != expect):
        raise ProtoError("ID", expect, None, f"0x{fid:03X}")
    data = bytes(data)
    if len(data) != msg.length:
        raise ProtoError("DLC", msg.name, None, f"{len(data)} bytes, expected {msg.length}")
    sel = _selector(msg)
    page: int | None = None
    if sel is not None:  # cantools refuses unknown pages itself, but without naming the rule
        page = (int.from_bytes(data, "little") >> sel.start) & ((1 << sel.length) - 1)
        _check_raw(msg, sel, page)
        if page not in _pages(msg):
            raise ProtoError("MUX", msg.name, sel.name, f"no page {page}")
    raw = _numbers(msg.decode(data, decode_choices=False, scaling=False, allow_truncated=False, allow_excess=False))
    for sig in _page_signals(msg, page):
        _check_raw(msg, sig, raw[sig.name])
    phys = _numbers(msg.decode(data, decode_choices=False, scaling=True, allow_truncated=False, allow_excess=False))
    return msg.name, node, phys


def _numbers(decoded: object) -> Values:
    """cantools' decode result of a plain message with decode_choices=False: numbers by name."""
    return dict(cast(Values, decoded))


def _check_raw(msg: Message, sig: Signal, raw: float) -> None:
    lo, hi = raw_range(sig)
    if not lo <= raw <= hi:
        raise ProtoError("RANGE", msg.name, sig.name, f"raw {raw} outside [{lo}, {hi}]")
