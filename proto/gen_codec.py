#!/usr/bin/env python3
"""Generate the C tables of the fleet bus from proto/tsc.dbc (the single source of truth).

    gen_codec.py DBC OUT_DIR   ->  OUT_DIR/tsc_proto.h, OUT_DIR/tsc_proto.c

The DBC is read with cantools (strict). The generator also enforces what the C codec
(proto/tsc_codec.c) relies on and what the bus rules say: 11-bit ids, <= 8 bytes,
little-endian signals, factors of the form 10^-n, ranges on the raw grid, per-node
messages at node 0 with distinct functions, and signal names ending in their unit.
"""
import re
import struct
import sys
from pathlib import Path

import cantools

NODE_BITS = 7


class DbcError(Exception):
    pass


def snake(name):
    """PlanEpoch -> plan_epoch, OmegaMax_rad_s -> omega_max_rad_s, LoopRate_Hz -> loop_rate_hz."""
    parts = []
    for part in name.split("_"):
        parts.append(re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", part).lower())
    return "_".join(parts)


def per_node(msg):
    attr = msg.dbc.attributes.get("TSC_PerNode") if msg.dbc else None
    return bool(attr.value) if attr is not None else False


def frames_per_cycle(msg):
    """Frames a periodic message sends per cycle (TSC_FramesPerCycle, default 1)."""
    attr = msg.dbc.attributes.get("TSC_FramesPerCycle") if msg.dbc else None
    return int(attr.value) if attr is not None else 1


def auth_policy(msg):
    """TSC_Auth: 0 open, 1 followed by an authenticator, 2 TSC_ESTOP (STOP open, CLEAR authenticated)."""
    attr = msg.dbc.attributes.get("TSC_Auth") if msg.dbc else None
    return int(attr.value) if attr is not None else 0


def sender_code(msg):
    """1 HOST, 2 ROBOT, 3 both (the host at node 0)."""
    senders = set(msg.senders)
    if not senders or not senders <= {"HOST", "ROBOT"}:
        raise DbcError(f"{msg.name}: senders {sorted(senders)} are not HOST and/or ROBOT")
    return (1 if "HOST" in senders else 0) | (2 if "ROBOT" in senders else 0)


def raw_per_unit(sig):
    inv = 1.0 / sig.scale
    if abs(inv - round(inv)) > 1e-9 * inv or round(inv) < 1:
        raise DbcError(f"{sig.name}: factor {sig.scale} is not 1/integer")
    return int(round(inv))


def raw_of(sig, phys):
    raw = (phys - sig.offset) * raw_per_unit(sig)
    if abs(raw - round(raw)) > 1e-6:
        raise DbcError(f"{sig.name}: range end {phys} is not on the raw grid")
    return int(round(raw))


def f32(x):
    """x rounded to binary32, as the C codec holds it."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


def raw_in_c(sig, phys):
    """What tsc_codec_raw_range computes: lrintf((min - offset) * raw_per_unit) in binary32."""
    return round(f32(f32(f32(phys) - f32(sig.offset)) * f32(raw_per_unit(sig))))


def c_float(x):
    text = repr(float(x))
    return text + "f" if ("e" in text or "." in text) else text + ".0f"


def c_type(sig):
    if sig.scale != 1 or sig.offset != 0 or sig.is_float:
        return "float"
    if sig.length == 1 and not sig.is_signed:
        return "bool"
    for bits in (8, 16, 32):
        if sig.length <= bits:
            return ("int%d_t" if sig.is_signed else "uint%d_t") % bits
    raise DbcError(f"{sig.name}: {sig.length} bits")


def unit_suffix(unit):
    return unit.replace("/", "_")


def check(db):
    functions = {}
    for msg in db.messages:
        where = f"{msg.name} (0x{msg.frame_id:03X})"
        if msg.is_extended_frame or msg.frame_id > 0x7FF:
            raise DbcError(f"{where}: only 11-bit ids are allowed")
        if msg.length > 8:
            raise DbcError(f"{where}: payload over 8 bytes")
        if not msg.name.startswith("TSC_"):
            raise DbcError(f"{where}: message names start with TSC_")
        if per_node(msg) and msg.frame_id & ((1 << NODE_BITS) - 1):
            raise DbcError(f"{where}: per-node messages are listed at node 0")
        function = msg.frame_id >> NODE_BITS
        key = function if per_node(msg) else msg.frame_id
        if key in functions:
            raise DbcError(f"{where}: id range collides with {functions[key]}")
        functions[key] = msg.name
        for sig in msg.signals:
            swhere = f"{msg.name}.{sig.name}"
            if sig.byte_order != "little_endian":
                raise DbcError(f"{swhere}: only little-endian signals are supported")
            if sig.start + sig.length > 8 * msg.length:
                raise DbcError(f"{swhere}: outside the {msg.length}-byte payload")
            if sig.minimum is None or sig.maximum is None:
                raise DbcError(f"{swhere}: needs a [min|max] range")
            lo, hi = raw_of(sig, sig.minimum), raw_of(sig, sig.maximum)
            span_lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
            span_hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
            if not span_lo <= lo <= hi <= span_hi:
                raise DbcError(f"{swhere}: range [{sig.minimum}|{sig.maximum}] does not fit {sig.length} bits")
            # The codec computes in binary32: up to 2^19 it resolves 1/32 of a raw step, finer
            # than the 0.05 step the codec agreement test keeps from rounding ties.
            if raw_in_c(sig, sig.minimum) != lo or raw_in_c(sig, sig.maximum) != hi:
                raise DbcError(f"{swhere}: binary32 does not give the raw range [{lo}|{hi}] back")
            if max(abs(lo), abs(hi)) > 1 << 19:
                raise DbcError(f"{swhere}: raw range beyond +-2^19 (binary32 would round off-grid values)")
            if sig.multiplexer_ids and not 0 <= sig.multiplexer_ids[0] <= 127:
                raise DbcError(f"{swhere}: multiplexer page {sig.multiplexer_ids[0]} outside 0..127")
            if sig.unit and not sig.name.endswith("_" + unit_suffix(sig.unit)):
                raise DbcError(f"{swhere}: unit {sig.unit!r} must end the name (_{unit_suffix(sig.unit)})")
    # A nack names the refused signal by its 1-based index (BadSignal): its range must reach
    # the last signal of every message a robot answers.
    most = max((len(m.signals), m.name) for m in db.messages if "HOST" in m.senders)
    for msg in db.messages:
        for sig in msg.signals:
            if sig.name == "BadSignal" and sig.maximum < most[0]:
                raise DbcError(f"{msg.name}.BadSignal: range ends at {sig.maximum:g}, but {most[1]} "
                               f"has {most[0]} signals")
    # Value tables shared by name must agree everywhere.
    tables = {}
    for msg in db.messages:
        for sig in msg.signals:
            for value, name in (sig.choices or {}).items():
                per = tables.setdefault(snake(sig.name).upper(), {})
                if per.get(str(name), value) != value:
                    raise DbcError(f"{msg.name}.{sig.name}: {name} is {value} here, {per[str(name)]} elsewhere")
                per[str(name)] = value
    for table, entries in tables.items():
        values = list(entries.values())
        if len(set(values)) != len(values):
            raise DbcError(f"value table {table}: one value has two names")
    return tables


def generate(db, dbc_name):
    tables = check(db)
    msgs = sorted(db.messages, key=lambda m: m.frame_id)
    h, c = [], []
    banner = f"/* Generated from {dbc_name} by proto/gen_codec.py. Do not edit. */"
    h += [banner, "#ifndef TSC_PROTO_H", "#define TSC_PROTO_H", "", '#include "tsc_codec.h"', ""]
    h.append(f'#define TSC_PROTO_DBC_VERSION "{db.version}"')
    h.append(f"#define TSC_PROTO_MESSAGE_COUNT {len(msgs)}u")
    h.append("/* Signals of the message with the most: the size of a physical-value array. */")
    h.append(f"#define TSC_PROTO_SIGNALS_MAX {max(len(m.signals) for m in msgs)}u")
    h.append("")
    h.append("/* Value tables (DBC VAL_), merged by signal name. */")
    for table in sorted(tables):
        for name, value in sorted(tables[table].items(), key=lambda kv: kv[1]):
            h.append(f"#define TSC_WIRE_{table}_{name} {value}u")
    h.append("#ifndef TSC_CODEC_NO_NAMES")
    for table in sorted(tables):
        h.append(f"/* Name of a {table} value, or \"?\" if it has none. */")
        h.append(f"const char *tsc_wire_{table.lower()}_name(unsigned value);")
    h.append("#endif")
    h.append("")
    c += [banner, '#include "tsc_proto.h"', "", "#ifndef TSC_CODEC_NO_NAMES"]
    for table in sorted(tables):
        c.append(f"const char *tsc_wire_{table.lower()}_name(unsigned value)")
        c.append("{")
        c.append("    switch (value) {")
        for name, value in sorted(tables[table].items(), key=lambda kv: kv[1]):
            c.append(f'    case {value}u: return "{name}";')
        c.append('    default: return "?";')
        c.append("    }")
        c.append("}")
    c.append("#endif")
    c.append("")
    for msg in msgs:
        base = msg.name.lower()
        up = msg.name
        mux_index = next((i for i, s in enumerate(msg.signals) if s.is_multiplexer), -1)
        h.append(f"/* {msg.name}: {msg.comment or ''} */")
        h.append(f"#define {up}_ID 0x{msg.frame_id:03X}u{'  /* + node id */' if per_node(msg) else ''}")
        h.append(f"#define {up}_FUNCTION {msg.frame_id >> NODE_BITS}u")
        h.append(f"#define {up}_DLC {msg.length}u")
        if msg.cycle_time:
            h.append(f"#define {up}_PERIOD_MS {msg.cycle_time}u")
            h.append(f"#define {up}_FRAMES_PER_PERIOD {frames_per_cycle(msg)}u")
        for i, sig in enumerate(msg.signals):
            h.append(f"#define {up}_SIG_{snake(sig.name).upper()} {i + 1}u")
        h.append("typedef struct {")
        for sig in msg.signals:
            page = f" page {sig.multiplexer_ids[0]}" if sig.multiplexer_ids else ""
            rng = f"[{sig.minimum:g}, {sig.maximum:g}]{(' ' + sig.unit) if sig.unit else ''}"
            h.append(f"    {c_type(sig)} {snake(sig.name)}; /* {rng}{page} */")
        h.append(f"}} {base}_msg_t;")
        h.append(f"extern const tsc_codec_msg_t {base}_desc;")
        node_arg = "uint8_t node_id, " if per_node(msg) else ""
        h.append(f"int {base}_pack(const {base}_msg_t *msg, {node_arg}tsc_can_frame_t *out, tsc_codec_fault_t *fault);")
        node_out = ", uint8_t *node_id" if per_node(msg) else ""
        h.append(f"int {base}_unpack(const tsc_can_frame_t *in, {base}_msg_t *msg{node_out}, tsc_codec_fault_t *fault);")
        h.append("")

        c.append(f"static const tsc_codec_signal_t {base}_signals[{len(msg.signals)}] = {{")
        for sig in msg.signals:
            mux = sig.multiplexer_ids[0] if sig.multiplexer_ids else -1
            c.append(
                f'    {{TSC_CODEC_NAME("{sig.name}") {mux}, {sig.start}u, {sig.length}u, {"true" if sig.is_signed else "false"}, '
                f"{c_float(raw_per_unit(sig))}, {c_float(sig.offset)}, {c_float(sig.minimum)}, {c_float(sig.maximum)}}},"
            )
        c.append("};")
        c.append(f"const tsc_codec_msg_t {base}_desc = {{")
        c.append(f'    TSC_CODEC_NAME("{msg.name}") 0x{msg.frame_id:03X}u, {msg.length}u, {"true" if per_node(msg) else "false"}, '
                 f"{mux_index}, {len(msg.signals)}u, {base}_signals, {auth_policy(msg)}u, {sender_code(msg)}u")
        c.append("};")
        n = len(msg.signals)
        c.append(f"int {base}_pack(const {base}_msg_t *msg, {node_arg}tsc_can_frame_t *out, tsc_codec_fault_t *fault)")
        c.append("{")
        c.append("    if (msg == NULL) {")
        c.append("        return TSC_CODEC_EARG;")
        c.append("    }")
        c.append(f"    const float v[{n}] = {{")
        for sig in msg.signals:
            field = f"msg->{snake(sig.name)}"
            c.append(f"        {field if c_type(sig) == 'float' else '(float)' + field},")
        c.append("    };")
        c.append(f"    return tsc_codec_encode(&{base}_desc, {'node_id' if per_node(msg) else '0u'}, v, out, fault);")
        c.append("}")
        c.append(f"int {base}_unpack(const tsc_can_frame_t *in, {base}_msg_t *msg{node_out}, tsc_codec_fault_t *fault)")
        c.append("{")
        c.append("    if (msg == NULL) {")
        c.append("        return TSC_CODEC_EARG;")
        c.append("    }")
        c.append(f"    float v[{n}];")
        c.append(f"    int rc = tsc_codec_decode(&{base}_desc, in, v, {'node_id' if per_node(msg) else 'NULL'}, fault);")
        c.append("    if (rc != TSC_CODEC_OK) {")
        c.append("        return rc;")
        c.append("    }")
        for i, sig in enumerate(msg.signals):
            t = c_type(sig)
            expr = f"v[{i}]" if t == "float" else (f"v[{i}] != 0.0f" if t == "bool" else f"({t})v[{i}]")
            c.append(f"    msg->{snake(sig.name)} = {expr};")
        c.append("    return TSC_CODEC_OK;")
        c.append("}")
        c.append("")
    h.append("/* Every message, by frame id. */")
    h.append("extern const tsc_codec_msg_t *const tsc_proto_messages[TSC_PROTO_MESSAGE_COUNT];")
    h.append("")
    h.append("/* The message a received frame belongs to, or NULL (unknown id, extended/remote frame). */")
    h.append("const tsc_codec_msg_t *tsc_proto_find(uint32_t id, uint8_t flags);")
    h.append("")
    h.append("#endif")
    c.append("const tsc_codec_msg_t *const tsc_proto_messages[TSC_PROTO_MESSAGE_COUNT] = {")
    for msg in msgs:
        c.append(f"    &{msg.name.lower()}_desc,")
    c.append("};")
    c.append("const tsc_codec_msg_t *tsc_proto_find(uint32_t id, uint8_t flags)")
    c.append("{")
    c.append("    return tsc_codec_find(tsc_proto_messages, TSC_PROTO_MESSAGE_COUNT, id, flags);")
    c.append("}")
    return "\n".join(h) + "\n", "\n".join(c) + "\n"


def main(argv):
    if len(argv) != 3:
        print("usage: gen_codec.py DBC OUT_DIR", file=sys.stderr)
        return 2
    dbc, out = Path(argv[1]), Path(argv[2])
    try:
        db = cantools.database.load_file(str(dbc), strict=True, sort_signals=None)
        header, source = generate(db, dbc.name)
    except (DbcError, cantools.database.UnsupportedDatabaseFormatError, OSError) as err:
        print(f"{dbc}: {err}", file=sys.stderr)
        return 1
    out.mkdir(parents=True, exist_ok=True)
    for name, text in (("tsc_proto.h", header), ("tsc_proto.c", source)):
        tmp = out / (name + ".tmp")
        tmp.write_text(text)
        tmp.replace(out / name)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
