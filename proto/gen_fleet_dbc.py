#!/usr/bin/env python3
"""Generate the fleet DBC, which stock CAN tools decode as it is, from proto/tsc.dbc.

    gen_fleet_dbc.py DBC OUT.dbc           write OUT.dbc (proto/tsc_fleet.dbc)
    gen_fleet_dbc.py DBC OUT.dbc --check   exit 1 if OUT.dbc differs from what DBC gives

tsc.dbc lists each per-node message (TSC_PerNode = 1) once, at node 0; robot n sends and
receives it at id + n. Our codecs add the node themselves, but DBC has no construct that
tells cantools, SavvyCAN, BusMaster or a Vector tool to mask an 11-bit id (J1939's source
address works only for 29-bit ids), so they see most of our frames as unknown. The fleet
DBC therefore spells the node out: every per-node message appears once per node id 0..127,
as NAME at node 0 (the exact message of tsc.dbc) and NAME_N<n> at id + n, with the same
signals, ranges, units, value tables, comments and cycle times, and the node id in the
message attribute TSC_Node. Broadcast messages are copied unchanged.

The source is checked with the codec generator's own rules (gen_codec.check) first, and
the file is written by cantools' DBC writer, so it is the same bytes for the same source
and cantools version; `make test` fails when the committed file is stale.
"""
import sys
from collections import OrderedDict
from pathlib import Path

import cantools
from cantools.database.can import Message
from cantools.database.can.bus import Bus
from cantools.database.can.formats.dbc.dbc_specifics import DbcSpecifics
from cantools.database.can.formats.dbc.dbc_attribute import DbcAttribute
from cantools.database.can.formats.dbc.dbc_attribute_definition import DbcAttributeDefinition

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gen_codec import NODE_BITS, DbcError, check, per_node  # noqa: E402

ENCODING = "cp1252"  # what cantools' dump_file writes DBC files in
NODES = range(0, 1 << NODE_BITS)
NOTE = ("Generated from tsc.dbc by proto/gen_fleet_dbc.py: do not edit. Each per-node message "
        "is listed for every node id: NAME at node 0 and NAME_N<n> at id + n (attribute TSC_Node = n), "
        "so no id needs masking. The source, tsc.dbc: ")


def node_name(name, node):
    return name if node == 0 else f"{name}_N{node}"


def fleet(db):
    """`db` with every per-node message spelled out for nodes 0..127.

    The copies share their Signal objects (read-only here): cantools' writer deep-copies
    the database, and shared signals keep that copy 128 times smaller."""
    check(db)
    defs = OrderedDict((k, v) for k, v in db.dbc.attribute_definitions.items() if k != "TSC_PerNode")
    node_def = DbcAttributeDefinition("TSC_Node", default_value=0, kind="BO_", type_name="INT",
                                      minimum=0, maximum=NODES[-1])
    defs["TSC_Node"] = node_def  # TSC_PerNode goes: every id is now literal
    messages = []
    for msg in db.messages:
        for node in (NODES if per_node(msg) else [0]):
            attrs = OrderedDict((k, v) for k, v in msg.dbc.attributes.items() if k != "TSC_PerNode")
            if node:
                attrs["TSC_Node"] = DbcAttribute(node, node_def)
            messages.append(Message(
                frame_id=msg.frame_id | node, name=node_name(msg.name, node), length=msg.length,
                signals=msg.signals, comment=msg.comments, senders=msg.senders, send_type=msg.send_type,
                cycle_time=msg.cycle_time, dbc_specifics=DbcSpecifics(attributes=attrs, attribute_definitions=defs),
                is_extended_frame=msg.is_extended_frame, signal_groups=msg.signal_groups, sort_signals=None))
    # cantools keeps the file-level CM_ "..." as the bus comment (read-only): a new Bus.
    buses = [Bus(b.name, comment=NOTE + (b.comment or ""), baudrate=b.baudrate, fd_baudrate=b.fd_baudrate)
             for b in db.buses] or [Bus("", comment=NOTE)]
    dbc = DbcSpecifics(attributes=db.dbc.attributes, attribute_definitions=defs,
                       environment_variables=db.dbc.environment_variables, value_tables=db.dbc.value_tables)
    return cantools.database.can.Database(messages=messages, nodes=db.nodes, buses=buses, version=db.version,
                                          dbc_specifics=dbc, sort_signals=None)


def render(dbc_path):
    """The fleet DBC bytes of the DBC at `dbc_path`. Raises DbcError on a source the rules refuse."""
    db = cantools.database.load_file(str(dbc_path), strict=True, sort_signals=None)
    return fleet(db).as_dbc_string().encode(ENCODING)


def main(argv):
    args = [a for a in argv[1:] if a != "--check"]
    if len(args) != 2:
        print("usage: gen_fleet_dbc.py DBC OUT.dbc [--check]", file=sys.stderr)
        return 2
    src, dst = Path(args[0]), Path(args[1])
    try:
        text = render(src)
    except (DbcError, cantools.database.UnsupportedDatabaseFormatError, OSError) as err:
        print(f"{src}: {err}", file=sys.stderr)
        return 1
    if "--check" in argv:
        if not dst.exists() or dst.read_bytes() != text:
            print(f"{dst} is stale: run 'make proto-doc' (proto/gen_fleet_dbc.py {src} {dst})", file=sys.stderr)
            return 1
        return 0
    tmp = dst.with_name(dst.name + ".tmp")
    tmp.write_bytes(text)
    tmp.replace(dst)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
