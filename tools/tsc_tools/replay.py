"""tsc-replay: play a log back onto a bus, with its original timing, faster, or flat out.

Frame i goes out at start + (t_i - t_0) / speed on a monotonic clock (no drift from summed
sleeps); speed None (--fast) sends back to back. Error frames are skipped (a controller
cannot send them); gaps longer than max_gap_s are shortened to it.

Robots that hold the fleet key refuse a replayed recording (its freshness is old). With
--key-file the replay is the key holder's own: it sends only the recorded host commands,
each sealed afresh as this program's, after a freshness exchange with every robot; the
recorded authenticators, challenges and robot frames are left out.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence

import can

from . import cli, log, proto, sec


def replay(
    messages: Iterable[can.Message],
    bus: can.BusABC,
    speed: float | None = 1.0,
    accept: Callable[[can.Message], bool] | None = None,
    max_gap_s: float | None = None,
    stop: threading.Event | None = None,
    clock: Callable[[], float] = time.monotonic,
) -> int:
    """Send `messages` (can.Message, timestamps in seconds) on `bus`. Returns frames sent.

    speed: 1.0 original timing, 2.0 twice as fast, None as fast as possible.
    accept: predicate on a message (None: all). stop: threading.Event ending the replay.
    clock: the monotonic clock in seconds the timing follows."""
    if speed is not None and not speed > 0:
        raise ValueError(f"speed must be > 0 (or None for as fast as possible), not {speed}")
    stop = stop if stop is not None else threading.Event()
    sent = 0
    start = clock()
    t0: float | None = None
    prev_t: float | None = None
    offset = 0.0  # log time removed by shortened gaps
    for msg in messages:
        if stop.is_set():
            break
        if msg.is_error_frame or (accept is not None and not accept(msg)):
            continue
        if prev_t is not None and max_gap_s is not None and msg.timestamp - prev_t > max_gap_s:
            offset += msg.timestamp - prev_t - max_gap_s
        if t0 is None:
            t0 = msg.timestamp
        prev_t = msg.timestamp
        if speed is not None:
            due = start + (msg.timestamp - t0 - offset) / speed
            while not stop.is_set() and clock() < due:
                stop.wait(min(due - clock(), 0.2))
            if stop.is_set():
                break
        bus.send(_fresh(msg), timeout=1.0)
        sent += 1
    return sent


def host_command(msg: can.Message) -> bool:
    """A frame only the host sends (what a key holder's replay re-sends)."""
    found, _ = proto.find(msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame)
    return found is not None and set(found.senders) == {"HOST"}


def _fresh(msg: can.Message) -> can.Message:
    """A copy to transmit: same frame, no recorded channel or direction."""
    return can.Message(
        arbitration_id=msg.arbitration_id,
        is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame,
        dlc=msg.dlc,
        data=msg.data,
        is_fd=msg.is_fd,
        bitrate_switch=msg.bitrate_switch,
    )


def main(argv: Sequence[str] | None = None) -> int:
    cli.use_dbc_arg(argv)
    parser = argparse.ArgumentParser(prog="tsc-replay", description=__doc__.split("\n")[0])
    cli.add_bus_args(parser)
    cli.add_dbc_arg(parser)
    parser.add_argument("file", metavar="LOG", help=".log/.asc/.blf, candump -L text, or - for stdin")
    pace = parser.add_mutually_exclusive_group()
    pace.add_argument("--speed", type=cli.positive, default=1.0, metavar="X", help="time scale (default 1 = original)")
    pace.add_argument("--fast", action="store_true", help="as fast as possible")
    parser.add_argument(
        "--id",
        dest="ids",
        type=cli.id_filter,
        action="append",
        default=[],
        metavar="ID[:MASK]",
        help="only frames matching (hex; repeatable)",
    )
    parser.add_argument(
        "--message",
        dest="names",
        type=cli.message_name,
        action="append",
        default=[],
        metavar="NAME",
        help="only this DBC message, every node (repeatable)",
    )
    parser.add_argument("--max-gap", type=cli.positive, metavar="S", help="shorten longer silences to S seconds")
    sec.add_key_arg(parser)
    ns = parser.parse_args(argv)
    keys = sec.keys_from_args(ns)
    stop = threading.Event()
    bus = cli.open_bus(ns)
    accept = cli.frame_matcher(ns.ids, ns.names)
    if keys:
        secure = sec.SecureBus(bus, keys)
        secure.handshake(sec.EVERYONE)
        bus = secure
        matches = accept
        accept = lambda m: matches(m) and host_command(m)  # noqa: E731
    try:
        with cli.stop_on_signals(stop):
            sent = replay(log.read(ns.file), bus, None if ns.fast else ns.speed, accept, ns.max_gap, stop)
    except log.LogError as err:
        cli.die(str(err), 2)
    finally:
        bus.shutdown()
    print(f"tsc-replay: {sent} frames sent", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
