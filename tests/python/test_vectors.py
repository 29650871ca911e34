"""Every shared vector against cantools loading proto/tsc.dbc with strict=True."""
import pytest

from tsc_tools import proto
import vectors

VECTORS = vectors.load()


def ids(kind):
    return [v for v in VECTORS if v.kind == kind]


def as_int_if_whole(msg, values):
    """cantools wants ints for unscaled integer signals."""
    out = {}
    for name, value in values.items():
        sig = msg.get_signal_by_name(name)
        out[name] = int(value) if sig.scale == 1 and value == int(value) else value
    return out


def test_dbc_loads_strictly_and_every_message_has_a_vector():
    db = proto.database()
    assert db.messages, "no messages"
    covered = {v.message for v in VECTORS if v.kind == "ok"}
    assert covered == {m.name for m in db.messages}


@pytest.mark.parametrize("vec", ids("ok") + ids("rounds"), ids=lambda v: f"line{v.line}")
def test_encode(vec):
    msg = proto.message(vec.message)
    node = vec.frame_id & proto.NODE_MASK if proto.is_per_node(msg) else 0
    fid, data = proto.encode(vec.message, as_int_if_whole(msg, vec.values), node)
    assert (fid, data.hex().upper()) == (vec.frame_id, vec.payload.hex().upper())


@pytest.mark.parametrize("vec", ids("ok"), ids=lambda v: f"line{v.line}")
def test_decode(vec):
    name, node, values = proto.decode(vec.frame_id, vec.payload)
    msg = proto.message(name)
    assert name == vec.message
    assert node == (vec.frame_id & proto.NODE_MASK if proto.is_per_node(msg) else 0)
    for sig_name, expected in vec.values.items():
        lsb = msg.get_signal_by_name(sig_name).scale
        assert abs(values[sig_name] - expected) <= 0.01 * lsb, sig_name


@pytest.mark.parametrize("vec", ids("encode-refused"), ids=lambda v: f"line{v.line}")
def test_encode_refused(vec):
    msg = proto.message(vec.message)
    with pytest.raises(proto.ProtoError) as err:
        proto.encode(vec.message, as_int_if_whole(msg, vec.values), vec.node)
    assert err.value.reason == vec.reason
    assert (err.value.signal or "-") == vec.signal


@pytest.mark.parametrize("vec", ids("decode-refused"), ids=lambda v: f"line{v.line}")
def test_decode_refused(vec):
    expect = None if vec.message == "-" else vec.message
    with pytest.raises(proto.ProtoError) as err:
        proto.decode(vec.frame_id, vec.payload, vec.extended, vec.remote, expect=expect)
    assert err.value.reason == vec.reason
    assert (err.value.signal or "-") == vec.signal


# Which messages each answer's BadSignal (a 1-based signal index) must be able to name: a
# refusal whose index does not fit its own range cannot be encoded, and goes unanswered.
ANSWERED = {"TSC_ACK": ("TSC_CONFIG", "TSC_ESTOP", "TSC_POSE_FIX"), "TSC_WAYPOINT_ACK": ("TSC_WAYPOINT",)}


@pytest.mark.parametrize("answer", sorted(ANSWERED))
def test_bad_signal_can_name_every_signal_it_answers_for(answer):
    db = proto.database()
    bad = db.get_message_by_name(answer).get_signal_by_name("BadSignal")
    for name in ANSWERED[answer]:
        count = len(db.get_message_by_name(name).signals)
        assert bad.maximum >= count, f"{answer}.BadSignal max {bad.maximum} < {count} signals of {name}"
