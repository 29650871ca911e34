"""tsc-log: record the bus to .log (candump -L), .asc or .blf; decode any log to CSV; export MCAP.

Recording goes through python-can's own writers (can.Logger picks one by suffix) behind a
can.Notifier; a stop (duration over, Ctrl-C, SIGTERM) stops the Notifier (which stops the
writer) before the bus is shut down, so a BLF is complete whichever way the recording ends.

CSV (one row per frame, physical values, UTF-8, header row):
  t_s      frame timestamp in seconds as the log stores it (--relative: from the first frame)
  id       hex frame id, 0x181 (8 digits for an extended id)
  dlc      payload length;  data: payload hex
  message  DBC message name, empty if no message matches
  node     node id (0 on broadcast messages), empty if no message matches
  error    empty when decoded; else why not: the ProtoError text (wrong DLC, out of range,
           unknown page), 'no DBC message' or 'error frame'
  signals  Name=value pairs separated by spaces, in DBC order, each with the decimals of its LSB
With --message NAME only that message's frames are written and `signals` becomes one column
per signal of the message (empty where a multiplexed page lacks it).
"""

from __future__ import annotations

import argparse
import csv
import struct
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import TextIO

import can
from can.io.player import MESSAGE_READERS

from . import cli, names, proto, sec
from .proto import Values

FIXED = ["t_s", "id", "dlc", "data", "message", "node", "error"]


class _Counter(can.Listener):
    """Counts frames; a writer error in the Notifier thread ends the recording (via `stop`)."""

    def __init__(self, stop: threading.Event) -> None:
        self.frames, self._stop_event = 0, stop
        self.error: Exception | None = None  # not .stop: Listener.stop()

    def on_message_received(self, msg: can.Message) -> None:
        self.frames += 1

    def on_error(self, exc: Exception) -> None:
        self.error = self.error or exc
        self._stop_event.set()


def record(
    bus: can.BusABC, path: str | Path, duration_s: float | None = None, stop: threading.Event | None = None
) -> int:
    """Write every frame from `bus` to `path` (writer by suffix) until `duration_s` passed
    or `stop` (a threading.Event) is set. Returns the number of frames written.

    A writer error (e.g. BLF cannot number a channel named 'x-70000') ends the recording
    and is raised here, after the writer is closed."""
    stop = stop if stop is not None else threading.Event()
    writer = can.Logger(str(path))
    counter = _Counter(stop)
    notifier = can.Notifier(bus, [writer, counter], timeout=0.2)  # stop latency
    deadline = None if duration_s is None else time.monotonic() + duration_s
    try:
        while not stop.is_set():  # short waits: a signal handler gets to run promptly
            left = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
            if left <= 0:
                break
            stop.wait(left)
    finally:
        notifier.stop()  # joins its thread, then stops (flushes and closes) the writer
    if counter.error is not None:
        raise counter.error
    return counter.frames


class LogError(Exception):
    """A log that cannot be read; the text names the file and how far it got."""


def read(path: str | Path) -> Iterator[can.Message]:
    """can.Message objects from a log: any format python-can reads (.log, .asc, .blf, ...);
    a file of another suffix, or '-' (stdin), is read as can-utils `candump -L` text.
    A missing, unreadable or malformed log raises LogError."""
    frames = 0
    try:
        if str(path) == "-":
            reader: can.io.generic.MessageReader = can.CanutilsLogReader(sys.stdin)
        else:
            suffix = Path(path).suffix.lower()
            known = suffix in MESSAGE_READERS or suffix == ".gz"
            reader = can.LogReader(str(path)) if known else can.CanutilsLogReader(str(path))
        with reader:
            for msg in reader:
                frames += 1
                yield msg
    except (OSError, ValueError, IndexError, struct.error, EOFError) as err:
        where = f" after {frames} frames" if frames else ""
        raise LogError(f"{path}: cannot read the log{where}: {err or type(err).__name__}") from None


def decode_frame(msg: can.Message) -> tuple[str | None, int | None, Values, str]:
    """(message name or None, node or None, values dict, error text) of one frame."""
    if msg.is_error_frame:
        return None, None, {}, "error frame"
    data = bytes(msg.data or b"")
    found, node = proto.find(msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame)
    if found is None:
        return None, None, {}, "no DBC message"
    try:
        name, node, values = proto.decode(msg.arbitration_id, data, msg.is_extended_id, msg.is_remote_frame)
    except proto.ProtoError as err:
        return found.name, node, {}, str(err)
    return name, node, values, ""


def _text(message: str, sig_name: str, value: float, choices: bool) -> str:
    if choices:
        return names.choice_name(message, sig_name, value)
    return names.format_value(names.signal(message, sig_name), value)


def rows(
    messages: Iterable[can.Message], message: str | None = None, choices: bool = False, relative: bool = False
) -> Iterator[dict[str, object]]:
    """CSV rows (dicts keyed by column) for frames; see the module doc for the columns.

    `message`: keep only that message, one column per signal. `choices`: value-table
    names (TRACKING) instead of numbers. `relative`: t_s from the first frame."""
    t0: float | None = None
    for msg in messages:
        name, node, values, error = decode_frame(msg)
        if message is not None and name != message:
            continue
        t0 = msg.timestamp if t0 is None else t0
        row: dict[str, object] = {
            "t_s": f"{msg.timestamp - t0 if relative else msg.timestamp:.6f}",
            "id": f"0x{msg.arbitration_id:08X}" if msg.is_extended_id else f"0x{msg.arbitration_id:03X}",
            "dlc": msg.dlc,
            "data": bytes(msg.data or b"").hex().upper(),
            "message": name or "",
            "node": "" if node is None else node,
            "error": error,
        }
        texts = {s: _text(name, s, v, choices) for s, v in values.items()} if name else {}
        if message is None:
            row["signals"] = " ".join(f"{s}={v}" for s, v in texts.items())
        else:
            row.update(texts)
        yield row


def columns(message: str | None = None) -> list[str]:
    """The CSV header: the fixed columns, then `signals` or (with `message`) its signals."""
    if message is None:
        return FIXED + ["signals"]
    return FIXED + [s.name for s in proto.message(message).signals]


def write_csv(
    messages: Iterable[can.Message],
    out: TextIO,
    message: str | None = None,
    choices: bool = False,
    relative: bool = False,
) -> int:
    """Write the CSV of `messages` to the text stream `out`. Returns the number of rows."""
    writer = csv.DictWriter(out, fieldnames=columns(message), lineterminator="\n")
    writer.writeheader()
    n = 0
    for row in rows(messages, message, choices, relative):
        writer.writerow(row)
        n += 1
    return n


def main(argv: Sequence[str] | None = None) -> int:
    cli.use_dbc_arg(argv)
    parser = argparse.ArgumentParser(prog="tsc-log", description="Record the fleet bus, or decode a log to CSV.")
    cli.add_dbc_arg(parser)  # also before the command: tsc-log --dbc PATH decode ...
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record", help="record the bus to FILE (.log candump -L, .asc or .blf, by suffix)")
    cli.add_bus_args(rec, filters=True)
    rec.add_argument("file", metavar="FILE")
    cli.add_dbc_arg(rec)
    rec.add_argument(
        "--duration", type=cli.positive, metavar="S", help="stop after S seconds (default: Ctrl-C/SIGTERM)"
    )
    dec = sub.add_parser("decode", help="decode a log to CSV with physical values")
    dec.add_argument("file", metavar="LOG", help=".log/.asc/.blf, candump -L text, or - for stdin")
    dec.add_argument("-o", "--output", metavar="CSV", help="output file (default stdout)")
    dec.add_argument("--message", type=cli.message_name, help="only this message, one column per signal")
    dec.add_argument("--choices", action="store_true", help="value-table names instead of numbers")
    dec.add_argument("--relative", action="store_true", help="t_s from the first written frame")
    cli.add_dbc_arg(dec)
    exp = sub.add_parser("export", help="write a run (bus log, summary.json) as MCAP for Foxglove")
    exp.add_argument("file", metavar="RUN", help="a run folder (bus.log, summary.json) or a log file")
    exp.add_argument("--mcap", required=True, metavar="OUT", help="the .mcap file to write")
    exp.add_argument("--clients", metavar="CSV", help="clients (x,y[,w]); default: summary.json's")
    sec.add_key_arg(exp)
    cli.add_dbc_arg(exp)
    ns = parser.parse_args(argv)

    if ns.command == "export":
        return _export(ns)
    if ns.command == "record":
        stop = threading.Event()
        bus = cli.open_bus(ns)
        try:
            with cli.stop_on_signals(stop):
                frames = record(bus, ns.file, ns.duration, stop)
        except (OSError, ValueError, struct.error, can.CanError) as err:
            sys.exit(f"tsc-log: recording to {ns.file} failed: {err}")
        finally:
            bus.shutdown()
        print(f"tsc-log: {frames} frames to {ns.file}", file=sys.stderr)
        return 0
    try:
        out = open(ns.output, "w", newline="", encoding="utf-8") if ns.output else sys.stdout
    except OSError as err:
        cli.die(f"cannot write {ns.output}: {err.strerror or err}", 1)
    try:
        with cli.closed_pipe_ok():
            n = write_csv(read(ns.file), out, ns.message, ns.choices, ns.relative)
    except LogError as err:
        cli.die(str(err), 2)
    finally:
        if ns.output:
            out.close()
    print(f"tsc-log: {n} rows", file=sys.stderr)
    return 0


def _export(ns: argparse.Namespace) -> int:
    from . import coverage, mcap_export  # foxglove-sdk loads only for an export

    run = Path(ns.file)
    log_path = run / "bus.log" if run.is_dir() else run
    summary = log_path.parent / "summary.json"
    if not log_path.exists():
        cli.die(f"{log_path}: no such log", 2)
    try:
        clients = coverage.read_clients(ns.clients) if ns.clients else None
        counts = mcap_export.export(
            log_path, ns.mcap, summary if summary.exists() else None, clients, sec.keys_from_args(ns)
        )
    except (coverage.ClientsError, LogError) as err:
        cli.die(str(err), 2)
    except (OSError, ValueError) as err:
        cli.die(f"cannot write {ns.mcap}: {err}", 1)
    print(
        f"tsc-log: {ns.mcap}: "
        + ", ".join(f"{t} {n}" for t, n in sorted(counts.items()) if "/tsc/" not in t)
        + f", decoded {sum(n for t, n in counts.items() if '/tsc/' in t)}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
