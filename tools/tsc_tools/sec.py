"""Authenticated frames for the Python tools: the same scheme as proto/tsc_sec.h.

Keyed BLAKE2b from Python's hashlib (RFC 7693); keys derived from the fleet key file; the
freshness value (session, counter) of each sender; TSC_AUTH after every covered frame;
challenges and sync answers to learn a sender's freshness. Engine is the station (a host
program, node 0, for tsc-send and tsc-replay; a passive verifier for the monitor, tsc-web
and log export); SecureBus wraps a python-can bus so that send() seals and recv() returns
only frames that are open or verified.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import secrets
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import can
from cantools.database.can import Message

from . import proto

KEY_LEN = 32
MAC_LEN = 6
NONCE_LEN = 7
HOST = 0
EVERYONE = 255
SESSIONS = 2
HELD = 2  # entries held per sender (frames, at most one authenticator), as TSC_SEC_HELD
NONCE_LIFE_S = 2.0
COVERED, OPEN, BUT_STOP = 1, 0, 2
AUTH_ID, CHALLENGE_ID, SYNC_ID = 0x500, 0x580, 0x600
CLEAR = 2


class KeyError_(ValueError):
    """A key file that does not hold a fleet key."""


def parse_key(text: bytes, where: str = "key") -> bytes:
    """The fleet key of a key file's bytes: 64 hex digits, optionally one LF or CRLF."""
    hexpart = text[:64]
    rest = text[64:]
    bad = next((i for i, c in enumerate(hexpart) if chr(c) not in "0123456789abcdefABCDEF"), None)
    if bad is None and len(hexpart) == 64 and rest in (b"", b"\n", b"\r\n"):
        return bytes.fromhex(hexpart.decode())
    at = bad if bad is not None else min(len(text), 64)
    line = text[:at].count(b"\n") + 1
    col = at - (text[:at].rfind(b"\n") + 1) + 1
    end = " (the file ends early)" if at >= len(text) else ""
    raise KeyError_(f"{where}:{line}:{col}: not a fleet key: expected 64 hex digits on one line{end}")


def load_key(path: str | Path) -> bytes:
    """The fleet key in file `path`; KeyError_ or OSError name the file."""
    return parse_key(Path(path).read_bytes(), str(path))


def generate_key(path: str | Path) -> None:
    """A new random fleet key into `path` (mode 0600), refusing to overwrite one."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(KEY_LEN) + "\n")


def _kdf(fleet: bytes, label: str, node: int | None = None) -> bytes:
    msg = label.encode() + (bytes([node]) if node is not None else b"")
    return hashlib.blake2b(msg, key=fleet, digest_size=KEY_LEN).digest()


@dataclass
class Keys:
    """What node needs (tsc_sec_derive): node 0 keeps the fleet key and derives K_cmd per frame."""

    node: int
    host: bytes
    robot: bytes
    cmd: bytes = b""
    fleet: bytes = b""

    def command(self, target: int) -> bytes:
        return _kdf(self.fleet, "tsc-cmd-v1", target) if self.fleet else (self.cmd if target == self.node else b"")


def derive(fleet: bytes, node: int = HOST) -> Keys:
    """The keys of station `node` (0 = a host program) from the fleet key."""
    if not 0 <= node <= 127:
        raise ValueError(f"node id {node} outside 0..127")
    return Keys(
        node,
        _kdf(fleet, "tsc-host-v1"),
        _kdf(fleet, "tsc-robot-v1"),
        _kdf(fleet, "tsc-cmd-v1", node) if node else b"",
        fleet if node == HOST else b"",
    )


def mac(key: bytes, frame_id: int, data: bytes, fresh: bytes) -> bytes:
    """What TSC_AUTH carries: the first 48 bits of BLAKE2b-512 over the frame and freshness."""
    m = b"TSC1" + bytes([frame_id & 0xFF, frame_id >> 8, len(data)]) + bytes(data).ljust(8, b"\0") + fresh
    return hashlib.blake2b(m, key=key, digest_size=64).digest()[:MAC_LEN]


def _fresh(session: int, counter: int) -> bytes:
    return session.to_bytes(4, "little") + counter.to_bytes(4, "little")


def _msg_info(frame_id: int) -> tuple[Message | None, int | None]:
    """(message, node) of a frame id, or (None, None)."""
    return proto.find(frame_id)


def policy(msg: Message) -> int:
    """The message's TSC_Auth attribute: COVERED, OPEN or BUT_STOP (open unless it clears)."""
    attr = msg.dbc.attributes.get("TSC_Auth") if msg.dbc else None
    return int(attr.value) if attr is not None else OPEN


def covered(msg: Message, data: bytes) -> bool:
    """Whether this frame of `msg` needs an authenticator."""
    p = policy(msg)
    return p == COVERED or (p == BUT_STOP and len(data) >= 1 and data[0] == CLEAR)


def sender_of(msg: Message, node: int) -> int:
    """The sending station: the host (0) or the robot's node id."""
    return HOST if set(msg.senders) == {"HOST"} else node


def host_target(msg: Message, frame_id: int, data: bytes) -> int:
    """The robot a host frame addresses (0: every robot, or not addressed)."""
    if msg.name == "TSC_ESTOP":
        return data[1] if len(data) >= 2 and data[1] <= 127 else 0
    if set(msg.senders) == {"HOST"} and proto.is_per_node(msg):
        return frame_id & proto.NODE_MASK
    return 0


@dataclass
class _Peer:
    fresh: list[tuple[int, int]] = field(default_factory=list)  # [(session, counter)], most recently verified first
    held: list[_Held] = field(default_factory=list)  # , newest first
    challenge_due: bool = False
    challenged_t: float = -1e9
    used_t: float = -1e9  # last verified or synchronised


@dataclass
class _Held:
    """A covered frame waiting for its authenticator, or an authenticator (message None)."""

    frame_id: int
    data: bytes
    t: float
    message: can.Message | None
    tried: bool = False  # a frame an authenticator failed on


@dataclass
class Verdict:
    """What rx() made of a frame: deliver (act on `frame`), refused (with `reason`) or nothing."""

    deliver: can.Message | None = None
    refused: str = ""
    counter: int = 0


class Engine:
    """One station's authentication, as tsc_sec.h (node 0 = a host program).

    observer: a watcher (monitor, tsc-web, log export) rather than a host program: it never
    answers challenges, verifies the host's frames too, and learns every session from the
    sync answers it sees, trusting them without a nonce of its own. That is right for
    display and wrong for acting on frames (robots only take answers to their own nonces).
    challenges: whether it sends challenges (a live observer does, to learn the fleet; a log
    reader cannot)."""

    def __init__(
        self,
        keys: Keys,
        hold_s: float = 0.25,
        resync_s: float = 1.0,
        observer: bool = False,
        challenges: bool = True,
        seed: bytes | None = None,
    ) -> None:
        self.keys, self.node = keys, keys.node
        self.hold_s, self.resync_s, self.passive = hold_s, resync_s, observer
        self.challenges = challenges
        self._c = iter(range(1 << 32))
        self.rng: Callable[[int], bytes] = secrets.token_bytes
        if seed:
            self.rng = lambda n: hashlib.blake2b(
                b"TSC-PY" + seed + next(self._c).to_bytes(4, "little"), digest_size=n
            ).digest()
        self.session = int.from_bytes(self.rng(4), "little")
        self.counter = 0
        self.peers: dict[int, _Peer] = {}
        self.nonces: list[tuple[bytes, int, float]] = []  # [(nonce, target, t)]
        self.answers: dict[int, bytes] = {}  # challenger -> nonce
        self.challenge_all = challenges
        self.stats: dict[str, int] = dict(
            verified=0,
            refused_mac=0,
            refused_noauth=0,
            refused_unsynced=0,
            syncs_taken=0,
            syncs_sent=0,
            challenges_sent=0,
        )
        self.answered: set[int] = set()  # challengers answered at least once
        self.last_counter = 0

    # ---- keys
    def _key(self, sender: int, msg: Message, frame_id: int, data: bytes) -> bytes:
        if sender != HOST:
            return self.keys.robot
        target = 0 if msg.name == "TSC_AUTH_SYNC" else host_target(msg, frame_id, data)
        return self.keys.host if target == 0 else self.keys.command(target)

    # ---- sending
    def seal(self, msg: can.Message) -> list[can.Message]:
        """msg, and its authenticator when covered."""
        found, _ = _msg_info(msg.arbitration_id)
        if found is None or not covered(found, bytes(msg.data)):
            return [msg]
        key = self._key(self.node, found, msg.arbitration_id, bytes(msg.data))
        self.counter += 1
        self.last_counter = self.counter
        tag = mac(key, msg.arbitration_id, bytes(msg.data), _fresh(self.session, self.counter))
        return [msg, self._auth(self.counter, tag)]

    def _auth(self, counter: int, tag: bytes) -> can.Message:
        return can.Message(
            arbitration_id=AUTH_ID + self.node, data=counter.to_bytes(4, "little")[:2] + tag, is_extended_id=False
        )

    def challenge(self, target: int = EVERYONE) -> None:
        """Ask target for its freshness at the next poll."""
        if target == EVERYONE:
            self.challenge_all = True
        else:
            self.peers.setdefault(target, _Peer()).challenge_due = True

    def _challenge_frame(self, target: int, now: float) -> can.Message:
        nonce = self.rng(NONCE_LEN)
        # every live challenge: an answer to an earlier one to the same target may still come
        self.nonces = [n for n in self.nonces if now - n[2] <= NONCE_LIFE_S] + [(nonce, target, now)]
        self.stats["challenges_sent"] += 1
        return can.Message(arbitration_id=CHALLENGE_ID + self.node, data=bytes([target]) + nonce, is_extended_id=False)

    def poll(self, now: float) -> list[can.Message]:
        """Challenges and sync answers due; refuses held frames whose authenticator is late."""
        out: list[can.Message] = []
        for sender, p in self.peers.items():
            self._expire(sender, p, now)
        if not self.challenges:
            return out
        if self.challenge_all:
            self.challenge_all = False
            out.append(self._challenge_frame(EVERYONE, now))
            for p in self.peers.values():
                p.challenged_t = now
        for node, p in self.peers.items():
            if p.challenge_due and now - p.challenged_t >= self.resync_s:
                p.challenge_due, p.challenged_t = False, now
                out.append(self._challenge_frame(node, now))
        for challenger, nonce in list(self.answers.items()) if not self.passive else []:
            self.counter += 1
            data = self.session.to_bytes(4, "little") + self.counter.to_bytes(4, "little")
            f = can.Message(arbitration_id=SYNC_ID + self.node, data=data, is_extended_id=False)
            key = self.keys.host if self.node == HOST else self.keys.robot
            out += [f, self._auth(self.counter, mac(key, f.arbitration_id, data, nonce + bytes([challenger])))]
            self.stats["syncs_sent"] += 1
            self.answered.add(challenger)
        self.answers.clear()
        return out

    # ---- receiving
    def refused(self) -> int:
        """Frames refused so far (never acted on), as tsc_sec_refused."""
        return self.stats["refused_mac"] + self.stats["refused_noauth"] + self.stats["refused_unsynced"]

    def synced(self, sender: int) -> bool:
        p = self.peers.get(sender)
        return bool(p and p.fresh)

    def _relevant(self, sender: int, msg: Message, frame_id: int, data: bytes) -> bool:
        if sender != HOST or self.passive:
            return True
        if self.node == HOST:
            return False
        t = host_target(msg, frame_id, data)
        return msg.name == "TSC_AUTH_SYNC" or t in (0, self.node)

    def rx(self, m: can.Message, now: float) -> Verdict:
        """What to make of received frame `m` at time `now` (s, any monotonic clock)."""
        found, node = _msg_info(m.arbitration_id)
        if found is None or node is None or m.is_extended_id or m.is_remote_frame:
            return Verdict()
        data = bytes(m.data)
        sender = sender_of(found, node)
        if found.name == "TSC_AUTH_CHALLENGE":
            if not self.passive and sender != self.node and len(data) == 8 and data[0] in (self.node, EVERYONE):
                self.answers[sender] = data[1:8]
                p = self.peers.setdefault(sender, _Peer())
                # asked back when not synced, or none of its frames verified for resync_s (as tsc_sec.c)
                p.challenge_due = p.challenge_due or not p.fresh or now - p.used_t >= self.resync_s
            return Verdict()
        if sender == self.node and not (self.node == HOST and set(found.senders) == {"HOST"}):
            if not self.passive:
                return Verdict()  # a passive verifier (node 0) checks the host's own frames too
        elif not (found.name == "TSC_AUTH" or covered(found, data)) or (
            self.node == HOST and sender == HOST and found.name != "TSC_AUTH_SYNC" and not self.passive
        ):
            return Verdict(deliver=m)  # open (a STOP), or another host program's
        if sender == self.node and found.name != "TSC_AUTH" and not covered(found, data):
            return Verdict(deliver=m)
        p = self.peers.setdefault(sender, _Peer())
        self._expire(sender, p, now)
        if found.name == "TSC_AUTH":
            return self._on_auth(sender, p, data, now)
        if not p.fresh and found.name != "TSC_AUTH_SYNC":
            p.challenge_due = True
        return self._on_covered(sender, p, _Held(m.arbitration_id, data, now, m), found)

    # As tsc_sec.c: an authenticator is tried on the held frames, newest first, and kept a while
    # when it verifies none; a frame first tries the held authenticator; a frame that leaves
    # unverified is refused once (bad MAC if an authenticator failed on it, else missing).
    def _counts(self, sender: int, h: _Held) -> bool:
        if h.message is None:
            return False
        found, _ = _msg_info(h.frame_id)
        return found is not None and found.name != "TSC_AUTH_SYNC" and self._relevant(sender, found, h.frame_id, h.data)

    def _drop(self, sender: int, p: _Peer, k: int) -> Verdict:
        h = p.held.pop(k)
        if not self._counts(sender, h):
            return Verdict()
        key, why = ("refused_mac", "bad MAC") if h.tried else ("refused_noauth", "no authenticator")
        self.stats[key] += 1
        return Verdict(refused=why)

    def _expire(self, sender: int, p: _Peer, now: float) -> None:
        for k in reversed(range(len(p.held))):
            if now - p.held[k].t > self.hold_s:
                self._drop(sender, p, k)

    def _kind(self, sender: int, h: _Held) -> int:
        """0 a sync answer, 1 an authenticator, 2 another covered frame (as tsc_sec.c)."""
        return 1 if h.message is None else 0 if h.frame_id == SYNC_ID + sender else 2

    def _hold(self, sender: int, p: _Peer, h: _Held) -> Verdict:
        """As tsc_sec.c hold(): a frame to act on pushes out a sync answer, else the
        authenticator, else the oldest frame; a sync answer or an authenticator only takes a free
        slot or replaces an older one of its kind."""
        kind = self._kind(sender, h)
        oldest = {k: i for i, e in enumerate(p.held) for k in [self._kind(sender, e)]}
        if kind == 1 and 1 in oldest:
            drop = oldest[1]
        elif len(p.held) < HELD:
            drop = None
        elif kind == 0:  # over an older answer, else a frame an authenticator failed on
            tried = [i for i, e in enumerate(p.held) if e.tried]
            drop = oldest.get(0, tried[-1] if tried else None)
        elif kind == 2:
            drop = oldest.get(0, oldest.get(1, HELD - 1))
        else:
            drop = -1
        if drop == -1 or (drop is None and len(p.held) == HELD):
            return Verdict()  # an authenticator or a sync answer never pushes out a frame
        v = self._drop(sender, p, drop) if drop is not None else Verdict()
        p.held.insert(0, h)
        return v

    def _on_auth(self, sender: int, p: _Peer, auth: bytes, now: float) -> Verdict:
        for h in list(p.held):
            if h.message is None:
                continue
            v = self._pair(sender, p, h, auth, now)
            if not v.refused.startswith("bad MAC"):
                p.held.remove(h)
                return v
            if h.frame_id == SYNC_ID + sender:
                p.held.remove(h)  # a sync answer to another node's challenge, most likely: not kept
                continue
            h.tried = True
        return self._hold(sender, p, _Held(AUTH_ID + sender, auth, now, None))

    def _on_covered(self, sender: int, p: _Peer, h: _Held, found: Message) -> Verdict:
        if not p.fresh and found.name != "TSC_AUTH_SYNC" and self._relevant(sender, found, h.frame_id, h.data):
            p.challenge_due = True  # refused at once: holding it would only keep a sync answer out
            self.stats["refused_unsynced"] += 1
            return Verdict(refused="sender not synchronised")
        if self._relevant(sender, found, h.frame_id, h.data):
            for k, e in enumerate(p.held):
                if e.message is None:
                    v = self._pair(sender, p, h, e.data, h.t)
                    if not v.refused.startswith("bad MAC"):
                        del p.held[k]
                        return v
                    h.tried = True
                    break
        return self._hold(sender, p, h)

    def _pair(self, sender: int, p: _Peer, h: _Held, auth: bytes, now: float) -> Verdict:
        """auth on held frame h: deliver, nothing (a sync answer, not ours) or refused."""
        found, _ = _msg_info(h.frame_id)  # known: only decoded frames are held
        if found is None or not self._relevant(sender, found, h.frame_id, h.data):
            return Verdict()
        if len(auth) != 8:
            return Verdict(refused="bad MAC")
        wire, tag = int.from_bytes(auth[:2], "little"), auth[2:]
        if found.name == "TSC_AUTH_SYNC":  # not taken: not its authenticator, both wait on
            taken = self._take_sync(sender, p, h.frame_id, h.data, wire, tag, now)
            return Verdict() if taken else Verdict(refused="bad MAC")
        if not p.fresh:
            p.challenge_due = True
            self.stats["refused_unsynced"] += 1
            return Verdict(refused="sender not synchronised")
        key = self._key(sender, found, h.frame_id, h.data)
        for i, (session, last) in enumerate(p.fresh):
            c = (last & ~0xFFFF) | wire
            if c <= last:
                c += 0x10000
            if c <= 0xFFFFFFFF and mac(key, h.frame_id, h.data, _fresh(session, c)) == tag:
                p.fresh.pop(i)
                p.fresh.insert(0, (session, c))
                self.stats["verified"] += 1
                p.used_t = now
                return Verdict(deliver=h.message, counter=c)
        # asked only when none of its frames verified for resync_s (a restarted sender), as tsc_sec.c
        p.challenge_due = p.challenge_due or now - p.used_t >= self.resync_s
        return Verdict(refused="bad MAC (forged, replayed, corrupted or another key)")

    def _take_sync(self, sender: int, p: _Peer, fid: int, data: bytes, wire: int, tag: bytes, now: float) -> bool:
        if len(data) != 8:
            return False
        session, counter = int.from_bytes(data[:4], "little"), int.from_bytes(data[4:], "little")
        if counter & 0xFFFF != wire:
            return False
        key = self.keys.host if sender == HOST else self.keys.robot
        if self.passive:
            ok = True  # a verifier of someone else's exchange: no nonce of its own to check
        else:
            ok = any(
                now - t <= NONCE_LIFE_S
                and target in (sender, EVERYONE)
                and mac(key, fid, data, nonce + bytes([self.node])) == tag
                for nonce, target, t in self.nonces
            )
        if not ok:
            return False
        self.stats["syncs_taken"] += 1
        known = [f for f in p.fresh if f[0] == session]
        if known:
            counter = max(counter, known[0][1])
        p.fresh = [(session, counter)] + [f for f in p.fresh if f[0] != session][: SESSIONS - 1]
        p.challenge_due = False
        p.used_t = now
        return True


class SecureBus(can.BusABC):
    """A python-can bus whose send() seals and whose recv() returns only open or verified
    frames, answering challenges on the way. With keys None it passes frames through."""

    def __init__(
        self, bus: can.BusABC, keys: Keys | None = None, engine: Engine | None = None, **kwargs: object
    ) -> None:
        self.inner = bus
        self.engine = engine or (Engine(keys) if keys is not None else None)
        self.lock = threading.RLock()
        self.last_sent_counter: int | None = None  # freshness counter of the last covered frame sent
        self.channel_info = f"secure({getattr(bus, 'channel_info', '?')})"
        super().__init__(channel=getattr(bus, "channel", None), **kwargs)  # type: ignore[arg-type]

    def _now(self) -> float:
        return time.monotonic()

    def service(self) -> None:
        """Send the challenges and sync answers due."""
        if self.engine is None:
            return
        with self.lock:
            out = self.engine.poll(self._now())
        for m in out:
            self.inner.send(m)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """Send msg, sealed (followed by its TSC_AUTH) when the DBC covers it."""
        if self.engine is None or self.engine.passive:
            self.inner.send(msg, timeout)
            return
        with self.lock:
            frames = self.engine.seal(msg)
            self.last_sent_counter = self.engine.counter if len(frames) == 2 else None
        for m in frames:
            self.inner.send(m, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.engine is None:
            return self.inner.recv(timeout), False
        end = None if timeout is None else self._now() + timeout
        while True:
            self.service()
            left = None if end is None else max(0.0, end - self._now())
            m = self.inner.recv(0.02 if left is None else min(left, 0.02))
            if m is not None:
                with self.lock:
                    v = self.engine.rx(m, self._now())
                if v.deliver is not None:
                    return v.deliver, False
            if end is not None and self._now() >= end:
                return None, False

    def handshake(self, node: int, timeout: float = 3.0) -> bool:
        """Challenges robot `node` and waits until this side holds its freshness and has
        answered its challenge back: then the robot verifies what this program sends. With
        EVERYONE, challenges every robot and answers them for min(timeout, 1) s."""
        if self.engine is None:
            return True
        with self.lock:
            self.engine.challenge(node)
        end = self._now() + (min(timeout, 1.0) if node == EVERYONE else timeout)
        while self._now() < end:
            self.recv(0.05)
            e = self.engine
            if node != EVERYONE and e.synced(node) and node in e.answered:
                return True
        return node == EVERYONE

    def shutdown(self) -> None:
        super().shutdown()
        self.inner.shutdown()


def add_key_arg(parser: argparse.ArgumentParser) -> None:
    """--key-file FILE for a tool's command line."""
    parser.add_argument(
        "--key-file",
        metavar="FILE",
        help="the fleet key (64 hex digits): send authenticated frames, verify what is received",
    )


def keys_from_args(ns: argparse.Namespace, node: int = HOST) -> Keys | None:
    """The keys of --key-file (None without it); exits 2 naming the file on a bad key."""
    path = getattr(ns, "key_file", None)
    if not path:
        return None
    from .cli import die

    try:
        return derive(load_key(path), node)
    except (OSError, KeyError_) as exc:
        die(f"--key-file: {exc}", 2)


class Verifier:
    """Checks a recorded or live stream passively: verified(messages) yields the frames that
    are open or verified (with the log's own timestamps as the clock); stats counts the rest."""

    def __init__(self, keys: Keys, hold_s: float = 1.0) -> None:
        self.engine = Engine(keys, hold_s=hold_s, observer=True, challenges=False)

    @property
    def stats(self) -> dict[str, int]:
        return self.engine.stats

    def verified(self, messages: Iterable[can.Message]) -> Iterator[can.Message]:
        """The frames of `messages` that are open or verify, in order (error frames pass)."""
        for m in messages:
            if m.is_error_frame:
                yield m
                continue
            v = self.engine.rx(m, m.timestamp)
            if v.deliver is not None:
                yield v.deliver

    def summary(self) -> str:
        s = self.stats
        return (
            f"authentication: {s['verified']} frames verified, refused {s['refused_mac']} bad MAC, "
            f"{s['refused_noauth']} without authenticator, {s['refused_unsynced']} from unsynchronised senders"
        )


def passive_bus(bus: can.BusABC, keys: Keys) -> SecureBus:
    """bus, showing only open and verified frames (for watching: it never sends)."""
    return SecureBus(bus, engine=Engine(keys, hold_s=1.0, observer=True))
