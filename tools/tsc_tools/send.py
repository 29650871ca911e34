"""tsc-send: one host command onto the bus (waypoint, estop, clear, config page, pose fix).

Commands and their options come from the DBC: one subcommand per HOST message
(TSC_POSE_FIX -> pose-fix), one option per signal (OmegaMax_rad_s -> --omega-max-rad-s),
value-table names accepted (--profile KOBUKI), one-bit flags as bare switches (--final).
Values are encoded, and refused with the ProtoError text, before the bus is opened.

Exit status: 0 sent (and, with --wait-ack, accepted), 1 the robot refused, 2 bad values or
usage, 3 no answer within --wait-ack.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import can
from cantools.database.can import Message, Signal

from . import cli, names, proto, sec
from .fleet import bad_signal_name
from .proto import Values

SubParsers = argparse._SubParsersAction  # argparse's add_subparsers() result (no public name)

# Bus rules the DBC states in comments only (proto/README.md "Rules", CM_ BO_ texts):
NODE0_MEANS_ALL = {"TSC_CONFIG"}  # per-node messages where node 0 addresses every robot
TARGET = "TargetNode"  # broadcast messages that carry their target node in this signal
ANSWER = {"TSC_WAYPOINT": "TSC_WAYPOINT_ACK"}  # the robot answers anything else with TSC_ACK
ANSWERED_ONLY_IF_REFUSED = {"TSC_POSE_FIX"}
NEVER_ANSWERED = {"TSC_HOST_HEARTBEAT"}
ACCEPTED = {"OK", "DUPLICATE"}  # DUPLICATE: already queued, acknowledged and ignored
ESTOP = "TSC_ESTOP"
ESTOP_COMMANDS = {"estop": "STOP", "clear": "CLEAR"}  # subcommand -> TSC_ESTOP Command name

EXIT_OK, EXIT_REFUSED, EXIT_USAGE, EXIT_NO_ANSWER = 0, 1, 2, 3


@dataclass
class Command:
    """An encoded host command: what it is, whom it addresses, and its frame."""

    name: str
    node: int  # robot addressed, 0 = every robot
    frame_id: int
    data: bytes
    values: Values
    counter: int | None = None  # the freshness counter it went out with (authenticated), which TSC_ACK echoes

    def frame(self) -> can.Message:
        """The frame to send."""
        return can.Message(arbitration_id=self.frame_id, data=self.data, is_extended_id=False)

    def __str__(self) -> str:
        return (
            f"{self.name} -> {'every robot' if self.node == 0 else f'node {self.node}'}: "
            f"{self.frame_id:03X}#{self.data.hex().upper()}"
        )


@dataclass
class Answer:
    """A robot's answer to a Command: its message, values and Result name."""

    node: int
    name: str
    values: Values
    result: str
    answered: str  # the command's message name, which BadSignal indexes

    @property
    def accepted(self) -> bool:
        """Whether the robot took the command (OK, or DUPLICATE: queued already)."""
        return self.result in ACCEPTED

    def __str__(self) -> str:
        rest = " ".join(
            f"{s}={names.format_value(names.signal(self.name, s), v)}" for s, v in self.values.items() if s != "Result"
        )
        bad = bad_signal_name(self.answered, int(self.values.get("BadSignal", 0)))
        return f"node {self.node}: {self.name} {self.result} {rest}{f' ({bad})' if bad else ''}".rstrip()


def parse_value(msg: Message, sig: Signal, text: str) -> float:
    """Physical value of a command-line word: a value-table name or a number.

    Raises ProtoError ARG for a word that is neither, or a fraction on an integer signal."""
    number = names.choice_value(sig, text)
    if number is not None:
        return number
    try:
        value = float(text)
    except ValueError:
        raise proto.ProtoError("ARG", msg.name, sig.name, f"not a number or a value name: {text!r}") from None
    if sig.scale == 1 and sig.offset == 0 and math.isfinite(value):  # an integer signal
        if value != int(value):
            raise proto.ProtoError("ARG", msg.name, sig.name, f"not an integer: {text!r}")
        return int(value)
    return value


def build(name: str, values: Mapping[str, float], node: int) -> Command:
    """Encode message `name` with physical `values` for robot `node` (0 = every robot).

    Broadcast messages with a TargetNode signal carry `node` there. Raises ProtoError
    (the bus rules' refusal) on a bad value or a node the message cannot address."""
    msg = proto.message(name)
    values = dict(values)
    if proto.is_per_node(msg):
        if node == 0 and name not in NODE0_MEANS_ALL:
            raise proto.ProtoError(
                "ARG", name, None, "node 0 (every robot) only on " + ", ".join(sorted(NODE0_MEANS_ALL))
            )
        fid, data = proto.encode(name, values, node)
    else:
        if any(s.name == TARGET for s in msg.signals):
            values[TARGET] = node
            node_for_id = 0
        else:
            node_for_id = node
        fid, data = proto.encode(name, values, node_for_id)
    return Command(name, node, fid, data, values)


def is_answer(cmd: Command, name: str, node: int, values: Values) -> bool:
    """Whether a decoded frame answers `cmd`."""
    if name != ANSWER.get(cmd.name, "TSC_ACK") or (cmd.node and node != cmd.node):
        return False
    if name == "TSC_WAYPOINT_ACK":
        return values["PlanEpoch"] == cmd.values["PlanEpoch"] and values["Seq"] == cmd.values["Seq"]
    page = next((cmd.values[s.name] for s in proto.message(cmd.name).signals if s.is_multiplexer), 0)
    if cmd.counter is not None and values.get("Counter") != cmd.counter & 0xFFFF:
        return False  # the answer to another transmission
    return values["Function"] == cmd.frame_id >> proto.NODE_BITS and values["Page"] == page


def wait_answers(bus: can.BusABC, cmd: Command, timeout_s: float) -> list[Answer]:
    """Answers to `cmd` received within timeout_s: the first one for a single robot, every
    one that comes for node 0. Frames that do not decode are skipped."""
    answers = []
    deadline = time.monotonic() + timeout_s
    while (left := deadline - time.monotonic()) > 0:
        msg = bus.recv(timeout=left)
        if msg is None:
            break
        try:
            name, node, values = proto.decode(msg.arbitration_id, msg.data, msg.is_extended_id, msg.is_remote_frame)
        except proto.ProtoError:
            continue
        if is_answer(cmd, name, node, values):
            answers.append(Answer(node, name, values, names.choice_name(name, "Result", values["Result"]), cmd.name))
            if cmd.node:
                break
    return answers


def send(bus: can.BusABC, cmd: Command, wait_ack_s: float | None = None) -> list[Answer]:
    """Send `cmd` on `bus`; with wait_ack_s, return the answers (see wait_answers)."""
    bus.send(cmd.frame(), timeout=1.0)
    cmd.counter = getattr(bus, "last_sent_counter", None)
    return wait_answers(bus, cmd, wait_ack_s) if wait_ack_s else []


# Command line: every HOST message of the DBC becomes a subcommand.


def _signal_option(parser: argparse.ArgumentParser, sig: Signal) -> None:
    unit = f" {sig.unit}" if sig.unit else ""
    helptext = f"[{sig.minimum:g}, {sig.maximum:g}]{unit}"
    if sig.choices:
        helptext += " or " + "|".join(str(n) for n in sig.choices.values())
    if sig.comment:
        helptext += ". " + sig.comment.replace("%", "%%")
    flag = "--" + names.option_name(sig.name)
    if sig.length == 1 and not sig.choices:
        parser.add_argument(
            flag,
            dest=sig.name,
            nargs="?",
            const="1",
            default="0",
            metavar="0|1",
            help=helptext + " (bare flag = 1, default 0)",
        )
    else:
        parser.add_argument(flag, dest=sig.name, required=True, metavar="VALUE", help=helptext)


def _node_option(p: argparse.ArgumentParser, msg: Message) -> None:
    every = ", 0 = every robot" if msg.name in NODE0_MEANS_ALL else ""
    p.add_argument(
        "--node", type=int, default=argparse.SUPPRESS, metavar="N", help=f"robot node id 1..127{every} (required)"
    )


def _add_command(
    sub: SubParsers[argparse.ArgumentParser],
    common: argparse.ArgumentParser,
    cmd_name: str,
    msg: Message,
    signals: Sequence[Signal],
    fixed: Mapping[str, float | None],
    help_text: str,
) -> None:
    p = sub.add_parser(cmd_name, parents=[common], help=help_text, description=help_text)
    if proto.is_per_node(msg):
        _node_option(p, msg)
    elif any(s.name == TARGET for s in msg.signals):
        p.add_argument(
            "--node",
            type=int,
            default=0,
            metavar="N",
            help=f"robot node id 1..127, 0 = every robot (default 0; sent as {TARGET})",
        )
    else:
        p.set_defaults(node=0)
    for sig in signals:
        _signal_option(p, sig)
    p.set_defaults(message=msg.name, signals=[s.name for s in signals], fixed=fixed)


def parser() -> argparse.ArgumentParser:
    """The command line: one subcommand per HOST message of the DBC."""
    common = argparse.ArgumentParser(add_help=False)
    cli.add_bus_args(common)
    cli.add_dbc_arg(common)
    common.add_argument(
        "--wait-ack",
        type=cli.positive,
        default=argparse.SUPPRESS,
        metavar="S",
        help="wait up to S seconds for the robot's answer",
    )
    sec.add_key_arg(common)
    common.add_argument(
        "--handshake",
        type=cli.positive,
        default=3.0,
        metavar="S",
        help="with --key-file: wait up to S seconds for the freshness exchange (default 3)",
    )
    top = argparse.ArgumentParser(prog="tsc-send", description=__doc__.split("\n\n")[0])
    cli.add_dbc_arg(top)  # also before the command: tsc-send --dbc PATH waypoint ...
    sub = top.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for msg in proto.database().messages:
        if "HOST" not in msg.senders or msg.name.startswith("TSC_AUTH"):
            continue  # robots' messages, and the authentication layer's own
        doc = (msg.comment or msg.name).split(". ")[0]
        sel = next((s for s in msg.signals if s.is_multiplexer), None)
        plain = [s for s in msg.signals if not s.is_multiplexer and not s.multiplexer_ids and s.name != TARGET]
        if msg.name == ESTOP:
            cmd_sig = msg.get_signal_by_name("Command")
            for cmd_name, choice in ESTOP_COMMANDS.items():
                rest = [s for s in plain if s is not cmd_sig]
                _add_command(
                    sub,
                    common,
                    cmd_name,
                    msg,
                    rest,
                    {cmd_sig.name: names.choice_value(cmd_sig, choice)},
                    f"{ESTOP} with Command {choice}. {doc}",
                )
        elif sel is not None:
            paged = sub.add_parser(names.command_name(msg.name), parents=[common], help=doc, description=msg.comment)
            _node_option(paged, msg)
            pages = paged.add_subparsers(dest="page", required=True, metavar="PAGE")
            for number, page_name in (sel.choices or {}).items():
                sigs = plain + [s for s in msg.signals if s.multiplexer_ids and number in s.multiplexer_ids]
                _add_command(
                    pages,
                    common,
                    str(page_name).lower(),
                    msg,
                    sigs,
                    {sel.name: number},
                    f"{msg.name} page {number} {page_name}",
                )
        else:
            _add_command(sub, common, names.command_name(msg.name), msg, plain, {}, doc)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    cli.use_dbc_arg(argv)
    top = parser()
    ns = top.parse_args(argv)
    if "node" not in ns:
        top.error(f"{ns.command}: --node is required")
    wait_ack = getattr(ns, "wait_ack", None)
    msg = proto.message(ns.message)
    try:
        values = dict(ns.fixed)
        for sig_name in ns.signals:
            values[sig_name] = parse_value(msg, msg.get_signal_by_name(sig_name), getattr(ns, sig_name))
        cmd = build(ns.message, values, ns.node)
    except proto.ProtoError as err:
        print(f"tsc-send: refused, nothing sent: {err}", file=sys.stderr)
        return EXIT_USAGE
    keys = sec.keys_from_args(ns)
    bus = cli.open_bus(ns)
    if keys:
        bus = secure = sec.SecureBus(bus, keys)
        # A STOP is open to anyone and goes at once; anything else waits until the robot
        # knows this program's freshness (a challenge each way).
        is_stop = cmd.name == ESTOP and cmd.values.get("Command") == 1
        if not is_stop and not secure.handshake(cmd.node or sec.EVERYONE, ns.handshake):
            bus.shutdown()
            print(
                f"tsc-send: no freshness handshake with node {cmd.node} within {ns.handshake:g} s; nothing sent",
                file=sys.stderr,
            )
            return EXIT_NO_ANSWER
    try:
        send(bus, cmd)
        print(f"sent {cmd}", flush=True)
        if not wait_ack:
            return EXIT_OK
        if cmd.name in NEVER_ANSWERED:
            print(f"no answer expected: robots do not answer {cmd.name}")
            return EXIT_OK
        answers = wait_answers(bus, cmd, wait_ack)
    finally:
        bus.shutdown()
    for answer in answers:
        print(answer)
    if answers:
        return EXIT_OK if all(a.accepted for a in answers) else EXIT_REFUSED
    if cmd.name in ANSWERED_ONLY_IF_REFUSED:
        print(f"no refusal within {wait_ack:g} s ({cmd.name} is answered only when refused)")
        return EXIT_OK
    print(f"no answer within {wait_ack:g} s", file=sys.stderr)
    return EXIT_NO_ANSWER


if __name__ == "__main__":
    sys.exit(main())
