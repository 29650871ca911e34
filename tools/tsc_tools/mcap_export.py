"""A recorded run as MCAP for Foxglove and the ROS 2 tool chain (`tsc-log export --mcap`).

Written with foxglove-sdk's MCAP writer. Log times are the frames' own timestamps.

| topic | schema (encoding) | one message per |
|---|---|---|
| `/can/frames` | `tsc.CanFrame` (JSON): id, extended, dlc, data hex, message, node, error | frame |
| `/tsc/<MESSAGE>` | `tsc.<MESSAGE>` (JSON, from the DBC): node and the signals, physical values | decoded frame |
| `/robot/<n>/pose` | `foxglove.PoseInFrame` (protobuf), frame `field` | TSC_POSE of robot n |
| `/field/scene` | `foxglove.SceneUpdate`: robots, waypoints, clients by robot | every 0.25 s, and at the end |
| `/fleet/coverage` | `tsc.Coverage` (JSON): H_s, mean_arrival_s, clients per robot | with a scene, clients known |

Clients come from `summary.json` beside the log (or --clients); the assignment and H are
computed from the poses and speeds on the bus (tsc_tools.coverage). summary.json, when
present, is also stored whole as the MCAP metadata record `summary`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Protocol

import foxglove
from cantools.database.can import Message
from foxglove import Channel, Context, Schema
from foxglove.channels import PoseInFrameChannel, SceneUpdateChannel
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CylinderPrimitive,
    LinePrimitive,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

from . import coverage, log, proto, sec
from .fleet import Fleet

FRAME_ID = "field"
SCENE_PERIOD_S = 0.25
# Robot colours (matplotlib's tab10, as tsc-plot and tsc-web draw them), RGB 0..1.
PALETTE = [
    (0.122, 0.467, 0.706),
    (1.0, 0.498, 0.055),
    (0.173, 0.627, 0.173),
    (0.839, 0.153, 0.157),
    (0.58, 0.404, 0.741),
    (0.549, 0.337, 0.294),
    (0.89, 0.467, 0.761),
    (0.498, 0.498, 0.498),
    (0.737, 0.741, 0.133),
    (0.09, 0.745, 0.812),
]
_JSON_TYPES = {True: "number", False: "integer"}


def robot_color(index: int, alpha: float = 1.0) -> Color:
    """The colour of the index-th robot (matplotlib's tab10, as tsc-plot and tsc-web)."""
    r, g, b = PALETTE[index % len(PALETTE)]
    return Color(r=r, g=g, b=b, a=alpha)


def _stamp(t_s: float) -> Timestamp:
    sec = math.floor(t_s)
    return Timestamp(sec=int(sec), nsec=min(int(round((t_s - sec) * 1e9)), 999_999_999))


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _yaw(theta_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(theta_rad / 2), w=math.cos(theta_rad / 2))


def _json_schema(name: str, properties: dict[str, dict[str, Any]]) -> Schema:
    stamp = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
    body = {"type": "object", "title": name, "properties": {"timestamp": stamp, **properties}}
    return Schema(name=name, encoding="jsonschema", data=json.dumps(body).encode())


def _message_schema(msg: Message) -> Schema:
    props: dict[str, dict[str, Any]] = {"node": {"type": "integer", "description": "node id (0 on broadcast messages)"}}
    for sig in msg.signals:
        exact = sig.scale == 1 and sig.offset == 0
        props[sig.name] = {
            "type": _JSON_TYPES[not exact],
            "description": " ".join(x for x in (sig.unit, sig.comment) if x),
        }
    return _json_schema(f"tsc.{msg.name}", props)


FRAME_SCHEMA = _json_schema(
    "tsc.CanFrame",
    {
        "id": {"type": "integer"},
        "extended": {"type": "boolean"},
        "dlc": {"type": "integer"},
        "data": {"type": "string", "description": "payload, hex"},
        "message": {"type": "string"},
        "node": {"type": "integer"},
        "error": {"type": "string", "description": "why the frame was not decoded"},
    },
)
COVERAGE_SCHEMA = _json_schema(
    "tsc.Coverage",
    {
        "H_s": {"type": "number"},
        "mean_arrival_s": {"type": "number"},
        "clients_per_robot": {"type": "object", "additionalProperties": {"type": "integer"}},
    },
)


class _Channel(Protocol):
    """What _Writer.log needs of a foxglove channel, JSON or typed."""

    def log(self, message: Any, /, *, log_time: int | None = ...) -> None: ...


class _Writer:
    """The channels of one export, created on first use."""

    def __init__(self, path: Path) -> None:
        self.ctx = Context()
        self.mcap = foxglove.open_mcap(str(path), allow_overwrite=True, context=self.ctx)
        self.frames = Channel("/can/frames", schema=FRAME_SCHEMA, message_encoding="json", context=self.ctx)
        self.scene = SceneUpdateChannel("/field/scene", context=self.ctx)
        self.coverage = Channel("/fleet/coverage", schema=COVERAGE_SCHEMA, message_encoding="json", context=self.ctx)
        self.decoded: dict[str, Channel] = {}
        self.poses: dict[int, PoseInFrameChannel] = {}
        self.counts: dict[str, int] = {}

    def log(self, channel: _Channel, topic: str, message: Any, t_s: float) -> None:
        channel.log(message, log_time=_ns(t_s))
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def message_channel(self, name: str) -> Channel:
        if name not in self.decoded:
            self.decoded[name] = Channel(
                f"/tsc/{name}", schema=_message_schema(proto.message(name)), message_encoding="json", context=self.ctx
            )
        return self.decoded[name]

    def pose_channel(self, node: int) -> PoseInFrameChannel:
        if node not in self.poses:
            self.poses[node] = PoseInFrameChannel(f"/robot/{node}/pose", context=self.ctx)
        return self.poses[node]


def _scene(fleet: Fleet, clients: list[coverage.Client], t_s: float) -> tuple[SceneUpdate, dict[str, Any] | None]:
    """(SceneUpdate, coverage dict or None) of the fleet as it stands at t_s."""
    stamp = _stamp(t_s)
    posed = [(n, r, r.pose) for n, r in sorted(fleet.robots.items()) if r.pose is not None]
    robots = [n for n, _, _ in posed]
    entities = []
    for i, (node, r, pose) in enumerate(posed):
        x, y, th = pose["X_m"], pose["Y_m"], pose["Theta_rad"]
        d = 2 * r.radius_m
        at = Pose(position=Vector3(x=x, y=y, z=0.05), orientation=_yaw(th))
        shapes: dict[str, Any] = {
            "cylinders": [
                CylinderPrimitive(
                    pose=at, size=Vector3(x=d, y=d, z=0.1), bottom_scale=1.0, top_scale=1.0, color=robot_color(i, 0.8)
                )
            ],
            "arrows": [
                ArrowPrimitive(
                    pose=Pose(position=Vector3(x=x, y=y, z=0.11), orientation=_yaw(th)),
                    shaft_length=r.radius_m,
                    shaft_diameter=0.03,
                    head_length=0.08,
                    head_diameter=0.08,
                    color=Color(r=0, g=0, b=0, a=1),
                )
            ],
        }
        waypoints = [(w["X_m"], w["Y_m"]) for _, w in sorted(r.waypoints.items())[-16:]]
        if waypoints:
            shapes["lines"] = [
                LinePrimitive(
                    thickness=0.02,
                    points=[Point3(x=x, y=y, z=0.01)] + [Point3(x=wx, y=wy, z=0.01) for wx, wy in waypoints],
                    color=robot_color(i, 0.6),
                )
            ]
        entities.append(SceneEntity(timestamp=stamp, frame_id=FRAME_ID, id=f"robot/{node}", **shapes))
    cov = None
    speeds = [v for _, r, _ in posed if (v := r.speed_m_s)]
    if clients and robots and len(speeds) == len(robots) and all(v > 0 for v in speeds):
        poses = [(pose["X_m"], pose["Y_m"]) for _, _, pose in posed]
        served, _ = coverage.assign(clients, poses, speeds)
        H = coverage.cost(clients, poses, speeds)
        spheres = [
            SpherePrimitive(
                pose=Pose(position=Vector3(x=cx, y=cy, z=0.02)),
                size=Vector3(x=0.08, y=0.08, z=0.08),
                color=robot_color(int(k)),
            )
            for (cx, cy, _), k in zip(clients, served)
        ]
        entities.append(SceneEntity(timestamp=stamp, frame_id=FRAME_ID, id="clients", spheres=spheres))
        cov = {
            "timestamp": {"sec": stamp.sec, "nsec": stamp.nsec},
            "H_s": H,
            "mean_arrival_s": coverage.mean_arrival_s(H, clients),
            "clients_per_robot": {str(n): int((served == i).sum()) for i, n in enumerate(robots)},
        }
    return SceneUpdate(entities=entities), cov


def export(
    log_path: str | Path,
    out_path: str | Path,
    summary_path: str | Path | None = None,
    clients: list[coverage.Client] | None = None,
    keys: sec.Keys | None = None,
) -> dict[str, int]:
    """Write the run of `log_path` (any log tsc_tools.log.read takes) to `out_path` as MCAP.

    Clients: `clients` if given, else summary.json's. With keys (sec.Keys), only frames that
    are open or verify are exported. Returns {topic: messages written}.
    Raises log.LogError on an unreadable log (the MCAP is then removed)."""
    out_path = Path(out_path)
    summary = json.loads(Path(summary_path).read_text()) if summary_path else None
    if clients is None and summary:
        clients = [(c[0], c[1], c[2] if len(c) > 2 else 1.0) for c in summary.get("clients", [])]
    w = _Writer(out_path)
    fleet = Fleet()
    next_scene = None
    last_t = None
    try:
        if summary is not None:
            w.mcap.write_metadata("summary", {"summary.json": json.dumps(summary)})
        frames = log.read(log_path)
        for msg in sec.Verifier(keys).verified(frames) if keys is not None else frames:
            t = msg.timestamp
            name, node, values, error = log.decode_frame(msg)
            data = bytes(msg.data or b"")
            stamp = {"timestamp": {"sec": int(math.floor(t)), "nsec": _stamp(t).nsec}}
            w.log(
                w.frames,
                "/can/frames",
                {
                    **stamp,
                    "id": msg.arbitration_id,
                    "extended": msg.is_extended_id,
                    "dlc": msg.dlc,
                    "data": data.hex().upper(),
                    "message": name or "",
                    "node": -1 if node is None else node,
                    "error": error,
                },
                t,
            )
            fleet.update(msg)
            if name and node is not None and not error:
                w.log(w.message_channel(name), f"/tsc/{name}", {**stamp, "node": node, **values}, t)
                if name == "TSC_POSE":
                    w.log(
                        w.pose_channel(node),
                        f"/robot/{node}/pose",
                        PoseInFrame(
                            timestamp=_stamp(t),
                            frame_id=FRAME_ID,
                            pose=Pose(
                                position=Vector3(x=values["X_m"], y=values["Y_m"], z=0.0),
                                orientation=_yaw(values["Theta_rad"]),
                            ),
                        ),
                        t,
                    )
            next_scene = t if next_scene is None else next_scene
            if t >= next_scene:
                _log_scene(w, fleet, clients, t)
                next_scene = t + SCENE_PERIOD_S
            last_t = t
        if last_t is not None:
            _log_scene(w, fleet, clients, last_t)
    except BaseException:
        w.mcap.close()
        out_path.unlink(missing_ok=True)
        raise
    w.mcap.close()
    return w.counts


def _log_scene(w: _Writer, fleet: Fleet, clients: list[coverage.Client] | None, t: float) -> None:
    scene, cov = _scene(fleet, clients or [], t)
    w.log(w.scene, "/field/scene", scene, t)
    if cov is not None:
        w.log(w.coverage, "/fleet/coverage", cov, t)
