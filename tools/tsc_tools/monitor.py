"""tsc-monitor: a live table of the fleet from decoded frames.

`watch(bus, ...)` feeds a Fleet from a bus (functions take the bus, so tests drive them on
python-can's virtual bus); `render(fleet, now)` is the table as text. The command line
redraws the table in place on a terminal, or with --once / --duration / a pipe prints only
the final table; --file reads a recorded log instead of a bus.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable, Collection, Sequence

import can

from . import cli, log, names, proto, sec
from .fleet import Fleet, Robot
from .proto import Values

CLEAR = "\x1b[H\x1b[J"


def watch(
    bus: can.BusABC,
    fleet: Fleet | None = None,
    duration_s: float | None = None,
    stop: threading.Event | None = None,
    refresh_s: float = 0.5,
    draw: Callable[[Fleet, float | None], None] | None = None,
) -> tuple[Fleet, float | None]:
    """Feed `fleet` (a new Fleet if None) from `bus` until `duration_s` passed or `stop` is set.

    draw(fleet, now) is called about every refresh_s; `now` is in the frames' own time base
    (last frame timestamp plus the wall time since), so rates and ages are right whatever
    clock the interface stamps with. Returns (fleet, now)."""
    fleet = fleet if fleet is not None else Fleet()
    stop = stop if stop is not None else threading.Event()
    start = time.monotonic()
    last_wall = start

    def now() -> float | None:
        return None if fleet.last_t is None else fleet.last_t + (time.monotonic() - last_wall)

    next_draw = start
    while not stop.is_set():
        timeout = refresh_s
        if duration_s is not None:
            left = start + duration_s - time.monotonic()
            if left <= 0:
                break
            timeout = min(timeout, left)
        msg = bus.recv(timeout=timeout)
        if msg is not None:
            fleet.update(msg)
            last_wall = time.monotonic()
        if draw is not None and time.monotonic() >= next_draw:
            draw(fleet, now())
            next_draw = time.monotonic() + refresh_s
    return fleet, now()


def table(header: Sequence[object], rows: Sequence[Sequence[object]], right: Collection[int] = ()) -> list[str]:
    """Rows of strings as aligned text; columns whose index is in `right` right-aligned."""
    widths = [max(len(str(r[i])) for r in [header, *rows]) for i in range(len(header))]
    lines = []
    for row in [header, *rows]:
        cells = [str(c).rjust(w) if i in right else str(c).ljust(w) for i, (c, w) in enumerate(zip(row, widths))]
        lines.append("  ".join(cells).rstrip())
    return lines


def _num(message: str, sig_name: str, values: Values | None) -> str:
    if not values:
        return "-"
    return names.format_value(names.signal(message, sig_name), values[sig_name])


def _waypoint(robot: Robot) -> str:
    current = robot.current_waypoint()
    if current is None:
        return "-"
    epoch, seq, values = current
    where = "?" if values is None else f"({_num('TSC_WAYPOINT', 'X_m', values)}, {_num('TSC_WAYPOINT', 'Y_m', values)})"
    final = " final" if robot.status and robot.status.get("Final") else ""
    return f"{'?' if epoch is None else epoch}/{seq} {where}{final}"


def _diag(robot: Robot) -> str:
    """The TSC_DIAG pages heard so far: CAN (state, error counters, refused, frames lost on
    receive), LINK (loop overruns, base link bytes lost), BASE (the base's identity)."""
    d = robot.diag
    if not d:
        return "-"
    out = []
    if "CanState" in d:
        out.append(
            f"{names.choice_name('TSC_DIAG', 'CanState', d['CanState'])} tx{int(d['CanTxErrors'])} "
            f"rx{int(d['CanRxErrors'])} refused{int(d['FramesRefused'])} lost{int(d['CanRxOverruns'])}"
        )
    if "LoopOverruns" in d:
        out.append(f"overruns{int(d['LoopOverruns'])} base-lost{int(d['BaseRxOverruns'])}")
    if "BaseInfo" in d:
        info = names.choice_name("TSC_DIAG", "BaseInfo", d["BaseInfo"])
        if info == "IDENTIFIED":
            info = f"fw{int(d['FwMajor'])}.{int(d['FwMinor'])}.{int(d['FwPatch'])}"
        out.append(f"base {info}")
    return " ".join(out)


def render(fleet: Fleet, now: float | None = None) -> str:
    """The fleet table as text; `now` (frame time base) defaults to the newest frame's time."""
    now = (fleet.last_t or 0.0) if now is None else now  # 0.0: no frame yet, so nothing is timed
    span = 0.0 if fleet.first_t is None else now - fleet.first_t
    out = [
        f"tsc-monitor  {span:.1f} s  frames {fleet.frames}  robots {len(fleet.robots)}  "
        f"unknown {sum(e.count for e in fleet.unknown.values())}  "
        f"refused {sum(e.count for e in fleet.refused.values())}  error frames {fleet.error_frames}"
    ]
    hb = fleet.host.heartbeat
    host = "host: no heartbeat"
    if hb:
        host = (
            f"host: {names.choice_name('TSC_HOST_HEARTBEAT', 'HostState', hb['HostState'])} "
            f"epoch {int(hb['PlanEpoch'])}"
        )
    rate = fleet.host.rates.get("TSC_HOST_HEARTBEAT")
    if rate:
        host += f"  heartbeat {rate.rate(now):.1f}/s"
    if fleet.host.estop:
        host += f"  estop: {fleet.host.estop}"
    out += [host, ""]

    header = [
        "node",
        "state",
        "v_m_s",
        "age_s",
        "x_m",
        "y_m",
        "theta_rad",
        "waypoint",
        "alpha_rad",
        "rho_m",
        "flags",
        "diag",
        "refused",
        "command",
        "answer",
    ]
    rows: list[list[object]] = []
    for node in sorted(fleet.robots):
        r = fleet.robots[node]
        rows.append(
            [
                node if node else "0(all)",
                r.state_name or "-",
                _num("TSC_ROBOT_HEARTBEAT", "Speed_m_s", r.heartbeat),
                "-" if r.last_t is None else f"{now - r.last_t:.2f}",
                _num("TSC_POSE", "X_m", r.pose),
                _num("TSC_POSE", "Y_m", r.pose),
                _num("TSC_POSE", "Theta_rad", r.pose),
                _waypoint(r),
                _num("TSC_STATUS", "Alpha_rad", r.status),
                _num("TSC_STATUS", "Rho_m", r.status),
                ",".join(r.flags()) or "-",
                _diag(r),
                r.refused,
                r.command or "-",
                r.answer or "-",
            ]
        )
    out += table(header, rows, right={0, 2, 3, 4, 5, 6, 8, 9, 12}) if rows else ["no robots seen"]

    seen = [m.name for m in proto.database().messages if any(m.name in r.rates for r in fleet.robots.values())]
    if seen:
        out += ["", "frames/s"]
        rows = [
            [node, *(f"{r.rates[m].rate(now):.1f}" if m in r.rates else "-" for m in seen)]
            for node, r in sorted(fleet.robots.items())
        ]
        out += table(["node"] + [names.command_name(m) for m in seen], rows, right=set(range(len(seen) + 1)))
    if fleet.unknown:
        out += ["", "unknown frames (no DBC message)"]
        rows = [
            [_id(fid, ext), e.count, "R" if e.remote else len(e.data), e.data.hex(" ").upper()]
            for (fid, ext), e in sorted(fleet.unknown.items())
        ]
        out += table(["id", "count", "dlc", "last data"], rows, right={1, 2})
    if fleet.refused:
        out += ["", "refused frames (bus rules)"]
        rows = [[_id(fid), e.count, e.data.hex(" ").upper(), e.error] for fid, e in sorted(fleet.refused.items())]
        out += table(["id", "count", "last data", "error"], rows, right={1})
    return "\n".join(out) + "\n"


def _id(fid: int, extended: bool = False) -> str:
    return f"0x{fid:08X}" if extended else f"0x{fid:03X}"


def _redraw(fleet: Fleet, now: float | None) -> None:
    sys.stdout.write(CLEAR + render(fleet, now))
    sys.stdout.flush()


def main(argv: Sequence[str] | None = None) -> int:
    cli.use_dbc_arg(argv)
    parser = argparse.ArgumentParser(prog="tsc-monitor", description=__doc__.split("\n")[0])
    cli.add_bus_args(parser, filters=True)
    cli.add_dbc_arg(parser)
    parser.add_argument("--duration", type=cli.positive, metavar="S", help="stop after S seconds")
    parser.add_argument("--once", action="store_true", help="no live redraw: print the final table only")
    parser.add_argument("--refresh", type=cli.positive, default=0.5, metavar="S", help="redraw period (default 0.5 s)")
    parser.add_argument("--window", type=cli.positive, default=5.0, metavar="S", help="rate window (default 5 s)")
    parser.add_argument(
        "--file", metavar="LOG", help="read a log (.log/.asc/.blf/candump text, - = stdin) instead of a bus"
    )
    sec.add_key_arg(parser)
    ns = parser.parse_args(argv)
    keys = sec.keys_from_args(ns)
    fleet = Fleet(window_s=ns.window)
    if ns.file:
        verifier = sec.Verifier(keys) if keys else None
        try:
            frames = log.read(ns.file)
            for msg in verifier.verified(frames) if verifier else frames:
                fleet.update(msg)
        except log.LogError as err:
            cli.die(str(err), 2)
        with cli.closed_pipe_ok():
            sys.stdout.write(render(fleet))
            if verifier:
                print(verifier.summary())
        return 0
    live = sys.stdout.isatty() and not ns.once
    draw = _redraw if live else None
    stop = threading.Event()
    bus = cli.open_bus(ns)
    secure = sec.passive_bus(bus, keys) if keys else None
    if secure is not None:
        bus = secure
    try:
        with cli.stop_on_signals(stop):
            fleet, now = watch(bus, fleet, ns.duration, stop, ns.refresh, draw)
    finally:
        bus.shutdown()
    sys.stdout.write((CLEAR if live else "") + render(fleet, now))
    if secure is not None and secure.engine is not None:
        engine = secure.engine
        print(f"authentication: {engine.stats['verified']} frames verified, {engine.refused()} refused")
    return 0


if __name__ == "__main__":
    sys.exit(main())
