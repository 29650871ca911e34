"""What every tool's command line shares: python-can bus arguments, the DBC, clean stops, id parsing.

Bus arguments are python-can's own (can.cli): -i/--interface, -c/--channel, -b/--bitrate and
friends. Whatever is not given on the command line comes from python-can's configuration
(~/.canrc, can.ini, CAN_INTERFACE/CAN_CHANNEL/CAN_BITRATE, CAN_CONFIG), so a tool works on
socketcan, virtual, udp_multicast or a USB adapter alike. `--dbc PATH` replaces the DBC the
tools read (tsc_tools.proto: the packaged one, or TSC_DBC's).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Collection, Iterable, Iterator, Sequence
from typing import Any, NoReturn

import can
import can.cli
import cantools
from tqdm import tqdm

from . import proto


def add_bus_args(parser: argparse.ArgumentParser, filters: bool = False) -> None:
    """Add python-can's bus options (and --filter if `filters`) to `parser`."""
    can.cli.add_bus_arguments(parser, filter_arg=filters)


def add_dbc_arg(parser: argparse.ArgumentParser) -> None:
    """Add --dbc PATH to `parser` (for --help; use_dbc_arg() applies it)."""
    parser.add_argument(
        "--dbc", metavar="PATH", help="the DBC to use (default: $TSC_DBC, else the one installed with tsc_tools)"
    )


def use_dbc_arg(argv: Sequence[str] | None) -> None:
    """Load the DBC of --dbc PATH in `argv` (None: sys.argv), else the default one, before
    the full parse, which needs it already (tsc-send's subcommands, --message names). A DBC
    that cannot be read ends the tool with status 2, naming the file."""
    pre = argparse.ArgumentParser(prog=os.path.basename(sys.argv[0]), add_help=False, allow_abbrev=False)
    pre.add_argument("--dbc")
    path = pre.parse_known_args(sys.argv[1:] if argv is None else argv)[0].dbc
    try:
        proto.use_dbc(path)
    except (OSError, ValueError, cantools.database.Error) as err:
        where = f"--dbc {path}" if path else f"{proto.DBC_PATH} (TSC_DBC, else the packaged DBC)"
        die(f"{where}: cannot read the DBC: {getattr(err, 'strerror', None) or err}", 2)


def open_bus(ns: argparse.Namespace, **kwargs: Any) -> can.BusABC:
    """A can.Bus from parsed bus options; missing ones fall back to python-can's config.

    Raises SystemExit(2) with the cause on stderr when the bus cannot be opened."""
    try:
        return can.cli.create_bus_from_namespace(ns, **kwargs)
    except argparse.ArgumentError as exc:
        cause = exc.__cause__ or exc
        sys.exit(f"{os.path.basename(sys.argv[0])}: cannot open the bus: {cause}")


@contextlib.contextmanager
def stop_on_signals(stop: threading.Event) -> Iterator[threading.Event]:
    """Turn SIGINT (Ctrl-C) and SIGTERM into `stop.set()` while the block runs.

    Both then take the same clean shutdown path (a Notifier stopped before its bus, writers
    flushed). Outside the main thread signals cannot be caught: the block runs unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    handler = lambda signum, frame: stop.set()  # noqa: E731
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def closed_pipe_ok() -> Iterator[None]:
    """Let `tool | head` end quietly: a closed stdout ends the tool with status 0, no traceback."""
    try:
        yield
        sys.stdout.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        sys.exit(0)


def progress(
    iterable: Iterable[Any] | None = None, desc: str = "", total: float | None = None, unit: str = "step"
) -> tqdm:
    """A tqdm progress bar on stderr (step, count, elapsed, ETA) for long drivers.

    Drawn only when stderr is a terminal: pipes and CI logs get nothing from it."""
    return tqdm(
        iterable, desc=desc, total=total, unit=unit, file=sys.stderr, disable=None, dynamic_ncols=True, leave=False
    )


def positive(text: str) -> float:
    """argparse type: a number > 0 (seconds, scales, dots per inch)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0: {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: a whole number > 0."""
    value = positive(text)
    if value != int(value):
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}")
    return int(value)


def die(message: str, status: int) -> NoReturn:
    """End the tool with one line on stderr (prefixed with its name) and `status`."""
    print(f"{os.path.basename(sys.argv[0])}: {message}", file=sys.stderr)
    sys.exit(status)


def id_filter(text: str) -> tuple[int, int]:
    """argparse type: 'ID' or 'ID:MASK' (hex, 0x optional) -> (id, mask)."""
    try:
        fid, _, mask = text.partition(":")
        return int(fid, 16), int(mask, 16) if mask else 0x7FF
    except ValueError:
        raise argparse.ArgumentTypeError(f"not ID or ID:MASK in hex: {text!r}") from None


def message_name(text: str) -> str:
    """argparse type: a DBC message name."""
    try:
        return proto.message(text).name
    except KeyError:
        names = ", ".join(m.name for m in proto.database().messages)
        raise argparse.ArgumentTypeError(f"no message {text!r} in the DBC (have {names})") from None


def frame_matcher(ids: Sequence[tuple[int, int]] = (), names: Collection[str] = ()) -> Callable[[can.Message], bool]:
    """A predicate on can.Message: id matches one (id, mask), or the DBC message is named.

    No ids and no names: everything matches."""
    if not ids and not names:
        return lambda msg: True

    def match(msg: can.Message) -> bool:
        if any(msg.arbitration_id & mask == fid & mask for fid, mask in ids):
            return True
        found, _ = proto.find(msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame)
        return found is not None and found.name in names

    return match
