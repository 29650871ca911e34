"""tsc-web: a live view of the fleet in the browser, from the bus alone.

    tsc-web -i socketcan -c can0 [--clients FILE] [--host 127.0.0.1] [--port 8080]
    tsc-web --replay bus.log [--speed N] [--clients FILE]

An aiohttp server on python-can: frames (from the bus, or a recorded log played at its own
timing times --speed) feed tsc_tools.fleet.Fleet; every 100 ms, and at once when a robot
changes state, the page gets a JSON snapshot over a websocket (`/ws`; the same snapshot is
`GET /api/state`). Snapshots are built in a worker thread, so a STOP ALL never waits for
one, and never more than a quarter of the time: on a machine too slow for one every 100 ms
they come less often. The snapshot has the field (robots with footprint, heading, trail and
waypoints; clients with the robot serving them), each robot's state, speed, plan epoch and
last-heard age, H(t) and the mean arrival time (tsc_tools.coverage, from the poses and
speeds heard), the bus load and the event stream (nacks, losses, estops, refused frames).
The page (tsc_tools/web/) is plain HTML, JS and SVG served from here: no CDN.

STOP ALL (the page's button, or `POST /api/stop-all`) sends TSC_ESTOP Command=STOP,
TargetNode=0. A bus that cannot be opened is reported on the page (and retried every 2 s),
never a blank page; a bad --clients file ends tsc-web before it serves, naming FILE:LINE.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import can
import can.cli
from aiohttp import web

from . import cli, coverage, log, names, proto, sec
from .fleet import Fleet, Robot
from .proto import Values

STATIC = Path(__file__).resolve().parent / "web"
PUSH_PERIOD_S = 0.1
PUSH_SHARE = 0.25  # on a machine too slow for a snapshot every 100 ms, push less often instead
TRAIL_POINTS = 400
TRAIL_STEP_M = 0.02  # a trail point per 2 cm moved
LOST_AFTER_S = 1.5  # no frame from a robot for this long: an event, and shown as lost
HISTORY_PERIOD_S = 0.25
BITRATE = 500_000
EVENTS = 200


def frame_bits(dlc: int) -> int:
    """Classic CAN 2.0A frame with worst-case stuffing (as proto/dbc_doc.py budgets it)."""
    return 47 + 8 * dlc + (34 + 8 * dlc - 1) // 4


class View:
    """Everything the page shows, updated from frames (any thread) under one lock."""

    def __init__(self, clients: list[coverage.Client] | None, mode: str) -> None:
        self.lock = threading.Lock()
        self.fleet = Fleet()
        self.clients = clients or []
        self.mode = mode
        self.bus_error = ""
        self.bus_name = ""
        self.finished = False
        self.trails: dict[int, deque[tuple[float, float]]] = {}
        self.events: deque[dict[str, Any]] = deque(maxlen=EVENTS)
        self.history: deque[tuple[float, float, float]] = deque(maxlen=2400)  # (t, H_s, mean_arrival_s)
        self.next_history: float | None = None
        self.recent: deque[tuple[float, int]] = deque()  # (t, bits) in the last second
        self.lost: set[int] = set()
        self.changed = asyncio.Event()
        self.loop: asyncio.AbstractEventLoop | None = None
        # Replay: (log time of the last frame fed, time.monotonic() then, the next frame's log
        # time, speed). The clock runs on from a frame at the replay's speed but never past the
        # next frame, so a replay that falls behind (a busy machine) shows no false losses.
        self.replay_clock: tuple[float, float, float, float] | None = None

    def now(self) -> float:
        """Bus time now: the wall clock live, the log's clock in a replay."""
        if self.mode == "replay":
            if self.replay_clock is None or self.finished:
                return self.fleet.last_t or 0.0
            t, fed, next_t, speed = self.replay_clock
            return min(t + (time.monotonic() - fed) * speed, next_t)
        return time.time()

    def event(self, t: float, kind: str, text: str) -> None:
        """Add to the event stream (call with the lock held)."""
        self.events.append({"t": t, "kind": kind, "text": text})

    def feed(self, msg: can.Message) -> None:
        """Account for one frame (from any thread); wakes the pusher on a state change."""
        with self.lock:
            changed = self._feed(msg)
        if changed and self.loop is not None:
            self.loop.call_soon_threadsafe(self.changed.set)

    def _feed(self, msg: can.Message) -> bool:
        fleet, t = self.fleet, msg.timestamp
        before = {n: r.state for n, r in fleet.robots.items()}
        refused = sum(e.count for e in fleet.refused.values())
        fleet.update(msg)
        self.recent.append((t, frame_bits(msg.dlc)))
        while self.recent and self.recent[0][0] <= t - 1.0:
            self.recent.popleft()
        changed = False
        if sum(e.count for e in fleet.refused.values()) != refused:
            self.event(t, "refused", f"0x{msg.arbitration_id:03X}: {fleet.refused[msg.arbitration_id].error}")
        name, node, values, error = log.decode_frame(msg)
        if name and node is not None and not error:
            robot = fleet.robots.get(node)
            if name == "TSC_POSE":
                trail = self.trails.setdefault(node, deque(maxlen=TRAIL_POINTS))
                p = (values["X_m"], values["Y_m"])
                if not trail or abs(trail[-1][0] - p[0]) + abs(trail[-1][1] - p[1]) >= TRAIL_STEP_M:
                    trail.append(p)
            elif name in ("TSC_WAYPOINT_ACK", "TSC_ACK") and values["Result"] != 0:
                self.event(t, "nack", f"robot {node}: {robot.answer if robot else '?'}")
            elif name == "TSC_ESTOP":
                self.event(t, "estop", f"TSC_ESTOP {fleet.host.estop}")
                changed = True
            if robot is not None and before.get(node) != robot.state and robot.state is not None:
                changed = True
                if robot.state_name in ("ESTOP", "SAFE_STOP"):
                    self.event(t, "estop", f"robot {node}: {robot.state_name}")
            if robot is not None and node in self.lost and robot.last_t == t:
                self.lost.discard(node)
                self.event(t, "loss", f"robot {node}: heard again")
        if self.next_history is None or t >= self.next_history:
            self.next_history = t + HISTORY_PERIOD_S
            cov = self._coverage()
            if cov:
                self.history.append((t, cov["H_s"], cov["mean_arrival_s"]))
        return changed

    def _posed(self) -> list[tuple[int, Robot, Values]]:
        """(node, robot, its pose) of every robot heard with a pose, by node id."""
        return [(n, r, r.pose) for n, r in sorted(self.fleet.robots.items()) if r.pose is not None and n != 0]

    def _coverage(self) -> dict[str, Any] | None:
        moving = [(n, v, pose) for n, r, pose in self._posed() if (v := r.speed_m_s)]
        if not self.clients or not moving:
            return None
        nodes = [n for n, _, _ in moving]
        poses = [(pose["X_m"], pose["Y_m"]) for _, _, pose in moving]
        speeds = [v for _, v, _ in moving]
        served, _ = coverage.assign(self.clients, poses, speeds)
        H = coverage.cost(self.clients, poses, speeds)
        return {
            "H_s": H,
            "mean_arrival_s": coverage.mean_arrival_s(H, self.clients),
            "served": [nodes[int(i)] for i in served],
        }

    def check_losses(self) -> None:
        with self.lock:
            now = self.now()
            for n, r, _ in self._posed():
                if r.last_t is not None and now - r.last_t > LOST_AFTER_S and n not in self.lost and not self.finished:
                    self.lost.add(n)
                    self.event(now, "loss", f"robot {n}: not heard for {now - r.last_t:.1f} s")

    def snapshot(self) -> dict[str, Any]:
        """What the page draws (GET /api/state, pushed over /ws), JSON-ready."""
        with self.lock:
            now = self.now()
            fleet = self.fleet
            robots = []
            for n, r, pose in self._posed():
                wp = r.current_waypoint()
                robots.append(
                    {
                        "node": n,
                        "state": r.state_name or "?",
                        "x": pose["X_m"],
                        "y": pose["Y_m"],
                        "theta": pose["Theta_rad"],
                        "speed_m_s": r.speed_m_s,
                        "radius_m": r.radius_m,
                        "epoch": int(r.heartbeat["PlanEpoch"]) if r.heartbeat else None,
                        "age_s": None if r.last_t is None else max(0.0, now - r.last_t),
                        "lost": n in self.lost,
                        "trail": list(self.trails.get(n, [])),
                        "waypoints": [
                            [w["X_m"], w["Y_m"], int(w["Final"]), e]
                            for (e, _), w in sorted(r.waypoints.items())
                            if e == max(k[0] for k in r.waypoints)
                        ],
                        "target_seq": None if wp is None else wp[1],
                        "flags": r.flags(),
                    }
                )
            cov = self._coverage()
            span = (self.recent[-1][0] - self.recent[0][0]) if len(self.recent) > 1 else 0
            bits = sum(b for _, b in self.recent)
            host = fleet.host.heartbeat
            return {
                "mode": self.mode,
                "bus": {"name": self.bus_name, "error": self.bus_error, "finished": self.finished},
                "t": now,
                "frames": fleet.frames,
                "robots": robots,
                "clients": [[x, y, w, cov["served"][i] if cov else None] for i, (x, y, w) in enumerate(self.clients)],
                "coverage": None if cov is None else {"H_s": cov["H_s"], "mean_arrival_s": cov["mean_arrival_s"]},
                "history": list(self.history)[-600:],
                "load": {
                    "frames_s": len(self.recent) / max(span, 1.0) if span else 0.0,
                    "percent": 100.0 * bits / BITRATE / max(span, 1.0) if span else 0.0,
                },
                "host": None
                if host is None
                else {
                    "state": names.choice_name("TSC_HOST_HEARTBEAT", "HostState", host["HostState"]),
                    "epoch": int(host["PlanEpoch"]),
                },
                "events": list(self.events)[-60:],
            }


class Server:
    """The web side (page, API, websocket pushes) and the frame source: a bus or a replay."""

    def __init__(
        self,
        view: View,
        bus_ns: argparse.Namespace | None = None,
        replay: str | Path | None = None,
        speed: float = 1.0,
        keys: sec.Keys | None = None,
    ) -> None:
        self.view, self.bus_ns, self.replay, self.speed = view, bus_ns, replay, speed
        self.keys = keys  # sec.Keys: only open and verified frames are shown
        self.bus: can.BusABC | None = None
        self.notifier: can.Notifier | None = None
        self.sockets: set[web.WebSocketResponse] = set()
        self.stop = threading.Event()
        self.retry_at = time.monotonic() + 2.0

    # ---- bus side ----
    def open_bus(self) -> bool:
        """Open the bus of the command line's options; False (reason on the page) if it fails."""
        if self.bus_ns is None:
            with self.view.lock:
                self.view.bus_error = "no bus options"
            return False
        try:
            bus = can.cli.create_bus_from_namespace(self.bus_ns)
        except Exception as exc:  # noqa: BLE001 (python-can raises many kinds; all mean "no bus")
            cause = exc.__cause__ or exc
            with self.view.lock:
                self.view.bus_error = f"cannot open the bus ({_bus_text(self.bus_ns)}): {cause}"
            return False
        if self.keys is not None:
            bus = sec.passive_bus(bus, self.keys)  # shows open and verified frames only
        self.bus = bus
        known = bus.channel_info not in ("", "unknown")  # slcan, for one, leaves it "unknown"
        with self.view.lock:
            self.view.bus_error, self.view.bus_name = "", bus.channel_info if known else _bus_text(self.bus_ns)
        self.notifier = can.Notifier(bus, [self.view.feed], timeout=0.2)
        return True

    def play(self) -> None:
        """Replay thread: every frame at start + (t - t0) / speed."""
        if self.replay is None:
            return
        try:
            frames = list(log.read(self.replay))
            if self.keys is not None:
                frames = list(sec.Verifier(self.keys).verified(frames))
        except log.LogError as err:
            with self.view.lock:
                self.view.bus_error = str(err)
            return
        if not frames:
            with self.view.lock:
                self.view.bus_error = f"{self.replay}: no frames"
            return
        t0, start = frames[0].timestamp, time.monotonic()
        for k, msg in enumerate(frames):
            wait = start + (msg.timestamp - t0) / self.speed - time.monotonic()
            if wait > 0 and self.stop.wait(wait):
                return
            next_t = frames[k + 1].timestamp if k + 1 < len(frames) else msg.timestamp
            with self.view.lock:
                self.view.replay_clock = (msg.timestamp, time.monotonic(), next_t, self.speed)
            self.view.feed(msg)
        with self.view.lock:
            self.view.finished = True
        if self.view.loop is not None:
            self.view.loop.call_soon_threadsafe(self.view.changed.set)

    def stop_all(self) -> dict[str, Any]:
        """Send TSC_ESTOP STOP to every robot: {"ok": True} or {"ok": False, "error": why}."""
        if self.bus is None:
            why = "replay: no bus to send on" if self.replay else (self.view.bus_error or "no bus")
            return {"ok": False, "error": why}
        fid, data = proto.encode("TSC_ESTOP", {"Command": 1, "TargetNode": 0})
        try:
            self.bus.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        except can.CanError as err:
            return {"ok": False, "error": f"send failed: {err}"}
        with self.view.lock:
            self.view.event(self.view.now(), "estop", "STOP ALL sent from the page (TSC_ESTOP STOP -> all)")
        self.view.changed.set()
        return {"ok": True}

    # ---- web side ----
    async def index(self, request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def state(self, request: web.Request) -> web.Response:
        return web.json_response(self.view.snapshot())

    async def post_stop_all(self, request: web.Request) -> web.Response:
        return web.json_response(self.stop_all())

    async def ws(self, request: web.Request) -> web.WebSocketResponse:
        sock = web.WebSocketResponse(heartbeat=10)
        await sock.prepare(request)
        self.sockets.add(sock)
        try:
            await sock.send_str(json.dumps(self.view.snapshot()))
            async for msg in sock:
                if msg.type == web.WSMsgType.TEXT and json.loads(msg.data).get("cmd") == "stop_all":
                    reply = self.stop_all()
                    await sock.send_str(json.dumps({"reply": "stop_all", **reply}))
        finally:
            self.sockets.discard(sock)
        return sock

    async def pusher(self) -> None:
        """Push snapshots to the pages; check for lost robots and retry a missing bus."""
        view = self.view
        last_check = 0.0
        gap_s = 0.0  # least time between two pushes: PUSH_SHARE of it goes into building one
        while True:
            try:
                await asyncio.wait_for(view.changed.wait(), max(PUSH_PERIOD_S, gap_s))
            except asyncio.TimeoutError:
                pass
            view.changed.clear()
            if time.monotonic() - last_check > 0.5:
                last_check = time.monotonic()
                view.check_losses()
                if self.bus is None and self.replay is None and time.monotonic() >= self.retry_at:
                    self.retry_at = time.monotonic() + 2.0
                    self.open_bus()
            if self.sockets:
                # Built in a worker thread: a STOP ALL arriving meanwhile is handled at once
                # rather than after the snapshot (which takes a while on a slow machine).
                t = time.monotonic()
                text = await asyncio.to_thread(lambda: json.dumps(view.snapshot()))
                gap_s = (time.monotonic() - t) / PUSH_SHARE
                await asyncio.gather(
                    *(s.send_str(text) for s in list(self.sockets) if not s.closed), return_exceptions=True
                )
                await asyncio.sleep(max(0.0, t + gap_s - time.monotonic()))

    async def on_startup(self, app: web.Application) -> None:
        self.view.loop = asyncio.get_running_loop()
        if self.replay is not None:
            threading.Thread(target=self.play, daemon=True).start()
        else:
            self.open_bus()
        app["pusher"] = asyncio.create_task(self.pusher())

    async def on_cleanup(self, app: web.Application) -> None:
        app["pusher"].cancel()
        self.stop.set()
        if self.notifier is not None:
            self.notifier.stop()
        if self.bus is not None:
            self.bus.shutdown()

    def app(self) -> web.Application:
        """The aiohttp application: /, /api/state, /api/stop-all, /ws, /static/."""
        app = web.Application()
        app.router.add_get("/", self.index)
        app.router.add_get("/api/state", self.state)
        app.router.add_post("/api/stop-all", self.post_stop_all)
        app.router.add_get("/ws", self.ws)
        app.router.add_static("/static/", STATIC)
        app.on_startup.append(self.on_startup)
        app.on_cleanup.append(self.on_cleanup)
        return app


def _bus_text(ns: argparse.Namespace | None) -> str:
    parts = [f"{k} {getattr(ns, k)}" for k in ("interface", "channel") if getattr(ns, k, None)]
    return ", ".join(parts) or "python-can configuration"


def main(argv: Sequence[str] | None = None) -> int:
    cli.use_dbc_arg(argv)
    parser = argparse.ArgumentParser(prog="tsc-web", description="Live fleet view in the browser.")
    cli.add_bus_args(parser)
    cli.add_dbc_arg(parser)
    parser.add_argument("--clients", metavar="CSV", help="clients (tsc-plan CSV, x,y[,w]) for the assignment and H")
    parser.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8080, help="port to serve on (default 8080)")
    parser.add_argument("--replay", metavar="LOG", help="play a recorded run into the page instead of a bus")
    parser.add_argument("--speed", type=cli.positive, default=1.0, metavar="N", help="replay N times faster")
    sec.add_key_arg(parser)
    ns = parser.parse_args(argv)
    keys = sec.keys_from_args(ns)
    try:
        clients = coverage.read_clients(ns.clients) if ns.clients else None
    except coverage.ClientsError as err:
        cli.die(f"--clients: {err}", 2)
    if ns.replay and not Path(ns.replay).exists():
        cli.die(f"--replay: {ns.replay}: no such file", 2)
    view = View(clients, "replay" if ns.replay else "live")
    server = Server(view, bus_ns=ns, replay=ns.replay, speed=ns.speed, keys=keys)
    print(
        f"tsc-web: http://{ns.host}:{ns.port}/ ({'replay of ' + ns.replay if ns.replay else _bus_text(ns)})",
        file=sys.stderr,
        flush=True,
    )
    try:
        web.run_app(server.app(), host=ns.host, port=ns.port, print=None, handle_signals=True)
    except OSError as err:
        cli.die(f"cannot serve on {ns.host}:{ns.port}: {err.strerror or err}", 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
