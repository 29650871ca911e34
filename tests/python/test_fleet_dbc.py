"""proto/tsc_fleet.dbc: generated from proto/tsc.dbc, never stale, and the same bus spelled per node.

The readers on real bus logs (cantools decode, python-can + cantools, canmatrix) are in
tests/interop (make test-interop), on the logs of the demo pipeline."""
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

from tsc_tools import proto

ROOT = Path(__file__).resolve().parents[2]
SRC = ROOT / "proto" / "tsc.dbc"
FLEET = ROOT / "proto" / "tsc_fleet.dbc"
GEN = ROOT / "proto" / "gen_fleet_dbc.py"


@pytest.fixture(scope="module")
def fleet():
    return cantools.database.load_file(str(FLEET), strict=True, sort_signals=None)


def test_committed_fleet_dbc_is_what_the_generator_writes():
    """--check compares the bytes the generator would write with the committed file."""
    check = subprocess.run([sys.executable, str(GEN), str(SRC), str(FLEET), "--check"], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr


def test_check_mode_notices_a_stale_file(tmp_path):
    stale = tmp_path / "fleet.dbc"
    stale.write_bytes(FLEET.read_bytes().replace(b"TSC_POSE_N5", b"TSC_POSE_N6", 1))
    check = subprocess.run([sys.executable, str(GEN), str(SRC), str(stale), "--check"], capture_output=True, text=True)
    assert check.returncode == 1 and "stale" in check.stderr


def test_every_node_of_every_message_is_spelled_out(fleet):
    src = proto.database()
    by_id = {m.frame_id: m for m in fleet.messages}
    expected = 0
    for msg in src.messages:
        nodes = range(128) if proto.is_per_node(msg) else [0]
        for node in nodes:
            expected += 1
            copy = by_id[proto.frame_id(msg, node)]
            assert copy.name == (msg.name if node == 0 else f"{msg.name}_N{node}")
            assert copy.length == msg.length and copy.senders == msg.senders
            assert copy.cycle_time == msg.cycle_time and copy.comment == msg.comment
            assert copy.dbc.attributes.get("TSC_Node", None) is None if node == 0 else \
                copy.dbc.attributes["TSC_Node"].value == node
            assert [s.name for s in copy.signals] == [s.name for s in msg.signals]
            for a, b in zip(copy.signals, msg.signals):
                assert (a.start, a.length, a.is_signed, a.scale, a.offset, a.minimum, a.maximum, a.unit,
                        a.is_multiplexer, a.multiplexer_ids, a.choices, a.comment) == \
                       (b.start, b.length, b.is_signed, b.scale, b.offset, b.minimum, b.maximum, b.unit,
                        b.is_multiplexer, b.multiplexer_ids, b.choices, b.comment), f"{copy.name}.{a.name}"
    assert len(fleet.messages) == expected


def test_fleet_dbc_decodes_a_node_frame_as_our_codec_does(fleet):
    fid, data = proto.encode("TSC_WAYPOINT", {"PlanEpoch": 3, "Seq": 1, "Final": 1, "X_m": 1.5, "Y_m": -2.25}, node=77)
    assert fleet.get_message_by_frame_id(fid).name == "TSC_WAYPOINT_N77"
    assert fleet.decode_message(fid, data, decode_choices=False) == proto.decode(fid, data)[2]
