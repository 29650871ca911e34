"""The fleet as the bus shows it: per-robot state decoded from frames.

Pure bookkeeping: `Fleet.update(msg)` takes one can.Message (its own timestamp is the only
clock), nothing here reads a bus or the wall clock, so a scripted frame sequence gives a
reproducible state. Every frame is accounted for: decoded frames update their robot (or
the host), frames of no DBC message are kept raw in `unknown`, frames the bus rules refuse
(wrong DLC, out of range, unknown page) in `refused` with the ProtoError text.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import can

from . import names, proto
from .proto import Values

_K = TypeVar("_K")  # a table's key

# Footprint radius of a Kobuki base, used where TSC_STATUS carries no Radius_m.
KOBUKI_RADIUS_M = 0.177
# TSC_STATUS one-bit fault/condition signals, shown by short label when set.
STATUS_FLAGS = {"Saturated": "sat", "Detour": "detour", "BaseFault": "base", "CanErrorPassive": "can-passive"}


class RateMeter:
    """Frames per second over a sliding window of frame timestamps."""

    def __init__(self, window_s: float) -> None:
        self.window_s = window_s
        self.times: deque[float] = deque()

    def add(self, t: float) -> None:
        self.times.append(t)
        while self.times and self.times[0] <= t - self.window_s:
            self.times.popleft()

    def rate(self, now: float) -> float:
        """(n - 1) / (now - first) over the frames in (now - window, now]: exact for a
        periodic stream, and it decays to 0 once the stream stops."""
        recent = [t for t in self.times if now - self.window_s < t <= now]
        if len(recent) < 2 or now <= recent[0]:
            return 0.0
        return (len(recent) - 1) / (now - recent[0])


@dataclass
class Entry:
    """A frame kept as it came (unknown or refused), with how often it came."""

    count: int
    t: float
    data: bytes
    extended: bool = False
    remote: bool = False
    error: str = ""


@dataclass
class Robot:
    """One robot as the bus shows it: its newest frame of each kind, decoded."""

    node: int
    last_t: float | None = None  # last frame *from* the robot
    state: int | None = None
    state_t: float = float("-inf")
    pose: Values | None = None
    status: Values | None = None
    heartbeat: Values | None = None
    diag: Values | None = None
    waypoints: dict[tuple[int, int], Values] = field(default_factory=dict)  # (epoch, seq) -> TSC_WAYPOINT values
    epoch_sent: int | None = None
    speed_sent_m_s: float | None = None  # TSC_CONFIG MOTION page the host sent
    command: str = ""  # last host command addressed to this node
    answer: str = ""  # last TSC_WAYPOINT_ACK / TSC_ACK, decoded
    refused: int = 0
    rates: dict[str, RateMeter] = field(default_factory=dict)  # message name -> RateMeter

    @property
    def state_name(self) -> str | None:
        return None if self.state is None else names.choice_name("TSC_STATUS", "State", self.state)

    @property
    def speed_m_s(self) -> float | None:
        """Cruise speed: the robot's heartbeat, else the MOTION page the host sent, else None."""
        if self.heartbeat and self.heartbeat.get("Speed_m_s"):
            return self.heartbeat["Speed_m_s"]
        return self.speed_sent_m_s

    @property
    def radius_m(self) -> float:
        """Footprint radius: TSC_STATUS.Radius_m where the DBC has it, else a Kobuki's."""
        return (self.status or {}).get("Radius_m") or KOBUKI_RADIUS_M

    def flags(self) -> list[str]:
        """Labels of the TSC_STATUS flags that are set."""
        if not self.status:
            return []
        return [label for sig, label in STATUS_FLAGS.items() if self.status.get(sig)]

    def current_waypoint(self) -> tuple[int | None, int, Values | None] | None:
        """(epoch, seq, values or None) of the waypoint the robot reports tracking.

        The seq comes from TSC_STATUS, the epoch from the robot's heartbeat (else the
        newest epoch the host sent); x, y from the TSC_WAYPOINT the host sent, if seen."""
        if not self.status:
            return None
        seq = int(self.status["Seq"])
        epochs = [int(self.heartbeat["PlanEpoch"])] if self.heartbeat else []
        if self.epoch_sent is not None:
            epochs.append(self.epoch_sent)
        for epoch in epochs:
            if (epoch, seq) in self.waypoints:
                return epoch, seq, self.waypoints[(epoch, seq)]
        return (epochs[0] if epochs else None), seq, None


@dataclass
class Host:
    """The host as the bus shows it: its heartbeat, the last estop, its frame rates."""

    heartbeat: Values | None = None
    estop: str = ""
    rates: dict[str, RateMeter] = field(default_factory=dict)


class Fleet:
    """Decoded fleet state; feed it frames with update()."""

    def __init__(self, window_s: float = 5.0) -> None:
        self.window_s = window_s
        self.robots: dict[int, Robot] = {}
        self.host = Host()
        self.unknown: dict[tuple[int, bool], Entry] = {}  # (id, extended) -> Entry
        self.refused: dict[int, Entry] = {}  # id -> Entry
        self.error_frames = 0
        self.frames = 0
        self.first_t: float | None = None
        self.last_t: float | None = None
        # Per-node messages update their robot; broadcast ones the host.
        self._robot_handlers: dict[str, Callable[[Robot, Values, float], None]] = {
            "TSC_POSE": self._pose,
            "TSC_STATUS": self._status,
            "TSC_ROBOT_HEARTBEAT": self._robot_heartbeat,
            "TSC_DIAG": self._diag,
            "TSC_WAYPOINT": self._waypoint,
            "TSC_WAYPOINT_ACK": self._waypoint_ack,
            "TSC_ACK": self._ack,
            "TSC_CONFIG": self._config,
            "TSC_POSE_FIX": self._pose_fix,
        }
        self._host_handlers: dict[str, Callable[[Values, float], None]] = {
            "TSC_ESTOP": self._estop,
            "TSC_HOST_HEARTBEAT": self._host_heartbeat,
        }

    def robot(self, node: int) -> Robot:
        """The robot of node id `node`, created on first use."""
        if node not in self.robots:
            self.robots[node] = Robot(node)
        return self.robots[node]

    def update(self, msg: can.Message) -> None:
        """Account for one received frame. Never raises on frame content."""
        t = msg.timestamp
        self.frames += 1
        self.first_t = t if self.first_t is None else min(self.first_t, t)
        self.last_t = t if self.last_t is None else max(self.last_t, t)
        if msg.is_error_frame:
            self.error_frames += 1
            return
        data = bytes(msg.data or b"")
        found, node = proto.find(msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame)
        if found is None or node is None:
            self._keep(self.unknown, (msg.arbitration_id, msg.is_extended_id), t, data, msg)
            return
        try:
            name, node, values = proto.decode(msg.arbitration_id, data, msg.is_extended_id, msg.is_remote_frame)
        except proto.ProtoError as err:
            self._keep(self.refused, msg.arbitration_id, t, data, msg, str(err))
            if proto.is_per_node(found):
                self.robot(node).refused += 1
            return
        if proto.is_per_node(found):
            robot = self.robot(node)
            robot.rates.setdefault(name, RateMeter(self.window_s)).add(t)
            if "ROBOT" in found.senders:
                robot.last_t = t
            handle = self._robot_handlers.get(name)
            if handle:
                handle(robot, values, t)
        else:
            self.host.rates.setdefault(name, RateMeter(self.window_s)).add(t)
            handle_host = self._host_handlers.get(name)
            if handle_host:
                handle_host(values, t)

    @staticmethod
    def _keep(table: dict[_K, Entry], key: _K, t: float, data: bytes, msg: can.Message, error: str = "") -> None:
        old = table.get(key)
        table[key] = Entry((old.count if old else 0) + 1, t, data, msg.is_extended_id, msg.is_remote_frame, error)

    # Robot to host.
    def _set_state(self, robot: Robot, state: float, t: float) -> None:
        if t >= robot.state_t:
            robot.state, robot.state_t = int(state), t

    def _pose(self, robot: Robot, values: Values, t: float) -> None:
        robot.pose = values

    def _status(self, robot: Robot, values: Values, t: float) -> None:
        robot.status = values
        self._set_state(robot, values["State"], t)

    def _robot_heartbeat(self, robot: Robot, values: Values, t: float) -> None:
        robot.heartbeat = values
        self._set_state(robot, values["State"], t)

    def _diag(self, robot: Robot, values: Values, t: float) -> None:
        # TSC_DIAG is multiplexed: each page brings its own signals, the view keeps them all
        robot.diag = {**(robot.diag or {}), **values}

    def _waypoint_ack(self, robot: Robot, values: Values, t: float) -> None:
        robot.answer = (
            f"wp {int(values['PlanEpoch'])}/{int(values['Seq'])} "
            f"{_result('TSC_WAYPOINT_ACK', values)}{_bad_signal('TSC_WAYPOINT', values)}"
        )

    def _ack(self, robot: Robot, values: Values, t: float) -> None:
        answered = function_message(int(values["Function"]))
        what = names.command_name(answered) if answered else f"function {int(values['Function'])}"
        if answered == "TSC_CONFIG":
            what += " " + names.choice_name("TSC_CONFIG", "Page", values["Page"])
        robot.answer = f"{what} {_result('TSC_ACK', values)}{_bad_signal(answered, values)}"

    # Host to robot.
    def _waypoint(self, robot: Robot, values: Values, t: float) -> None:
        epoch, seq = int(values["PlanEpoch"]), int(values["Seq"])
        robot.waypoints[(epoch, seq)] = values
        robot.epoch_sent = epoch if robot.epoch_sent is None else max(robot.epoch_sent, epoch)
        robot.command = f"wp {epoch}/{seq}{' final' if values['Final'] else ''}"

    def _config(self, robot: Robot, values: Values, t: float) -> None:
        if "Speed_m_s" in values:
            targets = self.robots.values() if robot.node == 0 else [robot]
            for r in targets:
                r.speed_sent_m_s = values["Speed_m_s"]
        robot.command = "config " + names.choice_name("TSC_CONFIG", "Page", values["Page"])

    def _pose_fix(self, robot: Robot, values: Values, t: float) -> None:
        robot.command = "pose-fix"

    # Broadcast.
    def _estop(self, values: Values, t: float) -> None:
        target = int(values["TargetNode"])
        self.host.estop = (
            f"{names.choice_name('TSC_ESTOP', 'Command', values['Command'])} -> {target if target else 'all'}"
        )

    def _host_heartbeat(self, values: Values, t: float) -> None:
        self.host.heartbeat = values


def function_message(function: int) -> str | None:
    """Name of the DBC message with this function code (frame id >> 7), or None."""
    for msg in proto.database().messages:
        if msg.frame_id >> proto.NODE_BITS == function:
            return msg.name
    return None


def _result(message: str, values: Values) -> str:
    return names.choice_name(message, "Result", values["Result"])


def bad_signal_name(answered: str | None, index: int) -> str | None:
    """The signal a 1-based BadSignal index names in message `answered`, or None."""
    sigs = proto.message(answered).signals if answered else []
    return sigs[index - 1].name if 1 <= index <= len(sigs) else None


def _bad_signal(answered: str | None, values: Values) -> str:
    """' bad X_m' for a nonzero BadSignal."""
    index = int(values["BadSignal"])
    if not index:
        return ""
    return f" bad {bad_signal_name(answered, index) or f'signal {index}'}"
