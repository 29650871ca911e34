"""The Python side of authentication (tools/tsc_tools/sec.py): hashlib's keyed BLAKE2b
against RFC 7693, the shared vectors the C engine also checks, key files, and the engine's
handshake, replay and tamper refusals between a host and a robot in memory."""
import hashlib
from pathlib import Path

import can
import pytest

from tsc_tools import keys as tsc_keys
from tsc_tools import proto, sec

ROOT = Path(__file__).resolve().parents[2]
FLEET = bytes(range(32))


def test_rfc7693_appendix_a():
    assert hashlib.blake2b(b"abc").hexdigest() == (
        "ba80a53f981c4d0d6a2797b69f12f6e94c212f14685ac4b74b12bb6fdbffa2d1"
        "7d87c5392aab792dc252d5de4533cc9518d38aa8dbf1925ab92386edd4009923")


def test_rfc7693_appendix_e_selftest():
    def seq(n, seed):
        a, b, out = (0xDEAD4BAD * seed) & 0xFFFFFFFF, 1, bytearray()
        for _ in range(n):
            t = (a + b) & 0xFFFFFFFF
            a, b = b, t
            out.append(t >> 24)
        return bytes(out)
    grand = hashlib.blake2b(digest_size=32)
    for outlen in (20, 32, 48, 64):
        for inlen in (0, 3, 128, 129, 255, 1024):
            m = seq(inlen, inlen)
            grand.update(hashlib.blake2b(m, digest_size=outlen).digest())
            grand.update(hashlib.blake2b(m, digest_size=outlen, key=seq(outlen, outlen)).digest())
    assert grand.hexdigest() == "c23a7800d98123bd10f506c61e29da5603d763b8bbad2e737f5e765a7bccd475"


def test_shared_vectors():
    fleet, derives, macs = None, 0, 0
    for line in (ROOT / "proto/vectors/tsc_sec_vectors.txt").read_text().splitlines():
        f = line.split()
        if not f or f[0].startswith("#"):
            continue
        if f[0] == "fleet":
            fleet = bytes.fromhex(f[1])
        elif f[0] == "derive":
            k = sec.derive(fleet, int(f[1]))
            assert (k.host.hex(), k.robot.hex()) == (f[2], f[3])
            assert (k.cmd.hex() if int(f[1]) else "-") == f[4]
            derives += 1
        elif f[0] == "mac":
            data = b"" if f[3] == "-" else bytes.fromhex(f[3])
            assert sec.mac(bytes.fromhex(f[1]), int(f[2], 16), data, bytes.fromhex(f[4])).hex() == f[5]
            macs += 1
    assert derives >= 4 and macs >= 7


def test_key_files(tmp_path):
    good = tmp_path / "k"
    tsc_keys.main(["generate", str(good)])
    assert len(sec.load_key(good)) == 32 and good.stat().st_mode & 0o777 == 0o600
    with pytest.raises(SystemExit):
        tsc_keys.main(["generate", str(good)])  # never overwritten
    bad = tmp_path / "bad"
    bad.write_text("00" * 8 + "zz" + "00" * 23 + "\n")
    with pytest.raises(sec.KeyError_, match=r"bad:1:17: not a fleet key"):
        sec.load_key(bad)
    bad.write_text("00" * 31)
    with pytest.raises(sec.KeyError_, match="ends early"):
        sec.load_key(bad)


def test_key_page_holds_derived_keys_only(tmp_path):
    page = tsc_keys.key_page(FLEET, 3)
    k = sec.derive(FLEET, 3)
    assert len(page) == tsc_keys.PAGE_LEN and page[:4] == b"TSCK" and page[5] == 3
    assert page[8:40] == k.host and page[40:72] == k.robot and page[72:104] == k.cmd
    assert FLEET not in page


def _pair():
    host = sec.Engine(sec.derive(FLEET, 0), seed=b"h")
    robot = sec.Engine(sec.derive(FLEET, 3), seed=b"r")
    return host, robot


def _deliver(to, frames, t):
    return [v.deliver for v in (to.rx(m, t) for m in frames) if v.deliver is not None]


def _exchange(a, b, t):
    for k in range(4):
        _deliver(b, a.poll(t + k * 0.03), t + k * 0.03)
        _deliver(a, b.poll(t + k * 0.03), t + k * 0.03)


def _waypoint(seq=0):
    fid, data = proto.encode("TSC_WAYPOINT", dict(PlanEpoch=1, Seq=seq, Final=1, X_m=1.0, Y_m=2.0), 3)
    return can.Message(arbitration_id=fid, data=data, is_extended_id=False)


def test_engine_handshake_replay_and_tamper():
    host, robot = _pair()
    _exchange(robot, host, 0.0)
    assert robot.synced(0) and host.synced(3)
    w = host.seal(_waypoint())
    assert len(w) == 2 and w[1].arbitration_id == sec.AUTH_ID
    assert _deliver(robot, w, 1.0) == [w[0]]
    assert _deliver(robot, w, 1.1) == []  # replay
    w = host.seal(_waypoint(1))
    flipped = can.Message(arbitration_id=w[0].arbitration_id, data=bytes([w[0].data[0] ^ 1]) + bytes(w[0].data[1:]),
                          is_extended_id=False)
    assert _deliver(robot, [flipped, w[1]], 1.2) == []
    robot.poll(1.5)  # each refused once its wait is over
    assert robot.stats["refused_mac"] == 2 and robot.refused() == 2
    # neither an injected frame nor a forged authenticator between a frame and its own
    # displaces it (two held per sender; a bad MAC releases nothing)
    w = host.seal(_waypoint(2))
    forged = can.Message(arbitration_id=w[1].arbitration_id, data=bytes(w[1].data[:7]) + bytes([w[1].data[7] ^ 4]),
                         is_extended_id=False)
    assert _deliver(robot, [w[0], _waypoint(9), forged, w[1]], 1.6) == [w[0]]


def test_engine_takes_reordered_pairs_in_counter_order():
    """As tsc_sec.c (tests/unit/test_sec.c engine_reordered_frames): an authenticator before
    its frame, two pairs interleaved verify; a pair overtaken by a later one is refused."""
    host, robot = _pair()
    _exchange(robot, host, 0.0)
    a, b = host.seal(_waypoint(0)), host.seal(_waypoint(1))
    assert _deliver(robot, [a[1], a[0]], 1.0) == [a[0]]
    assert _deliver(robot, [b[0], host.seal(_waypoint(2))[0]], 1.1) == []
    c, d = host.seal(_waypoint(3)), host.seal(_waypoint(4))
    assert _deliver(robot, [c[0], d[0], c[1], d[1]], 1.2) == [c[0], d[0]]
    e, f = host.seal(_waypoint(5)), host.seal(_waypoint(6))
    assert _deliver(robot, [f[0], f[1], e[0], e[1]], 1.3) == [f[0]]
    robot.poll(2.0)
    assert robot.stats["refused_mac"] == 1 and robot.stats["refused_noauth"] == 2


def test_python_host_verifies_with_the_c_vectors_keys():
    """A frame the Python host seals verifies under the MAC the vectors file pins."""
    host = sec.Engine(sec.derive(FLEET, 0), seed=b"x")
    w = host.seal(_waypoint())
    fresh = host.session.to_bytes(4, "little") + host.counter.to_bytes(4, "little")
    assert bytes(w[1].data[2:]) == sec.mac(sec.derive(FLEET, 3).cmd, w[0].arbitration_id, bytes(w[0].data), fresh)
