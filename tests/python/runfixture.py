"""A synthetic dispatcher run folder, for tests and for the README picture.

`write_run(folder)` writes what tsc-dispatch --log DIR writes (summary.json,
trajectories.csv, bus.log in candump -L format), from a small made-up run shaped like the
paper's experiment (Fig. 6: two robots at 0.15 and 0.2 m/s, 50 clients in 3 m x 3 m): each
robot is an ideal unicycle at its constant speed with a saturated proportional heading law,
driving through two plan epochs: a first guess, then a re-plan at REPLAN_S to final points
found by a crude random search on H. It is test data, not a model of the robots or the
optimizer.

    python tests/python/runfixture.py OUT_DIR
"""

import csv
import json
import math
import random
import sys
from pathlib import Path

import can

from tsc_tools import proto

T0_S = 1_700_000_000.0  # absolute time of the run start in bus.log
DT_S = 0.02
OMEGA_MAX_RAD_S = 2.5
K_HEADING = 3.0
ARRIVAL_M = 0.05
REPLAN_S = 4.0
ROBOTS = [  # id, speed, start pose, epoch-1 waypoints (last = final)
    (1, 0.15, (0.15, 0.75, 0.0), [(0.45, 1.20), (0.86, 1.91)]),
    (2, 0.20, (0.36, 0.05, 0.0), [(0.90, 0.60), (1.76, 2.08)]),
]


def _wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def _mean_arrival_s(clients, poses, speeds):
    """Weighted mean over clients of the fastest straight-line arrival time."""
    total = sum(w for _, _, w in clients)
    return (
        sum(w * min(math.hypot(x - p[0], y - p[1]) / v for p, v in zip(poses, speeds)) for x, y, w in clients) / total
    )


def _improve(clients, points, speeds, rng, iters=400):
    """Final points with a lower H: accept random moves that lower it, shrinking the step."""
    points, step = [list(p) for p in points], 0.5
    best = _mean_arrival_s(clients, points, speeds)
    for _ in range(iters):
        i = rng.randrange(len(points))
        trial = [list(p) for p in points]
        trial[i] = [min(3.0, max(0.0, c + rng.gauss(0, step))) for c in points[i]]
        h = _mean_arrival_s(clients, trial, speeds)
        if h < best:
            points, best = trial, h
        step *= 0.99
    return [(round(x, 3), round(y, 3)) for x, y in points]


class _Robot:
    def __init__(self, rid, speed, start):
        self.id, self.speed = rid, speed
        self.x, self.y, self.theta = start
        self.queue, self.seq, self.epoch = [], 0, 0
        self.state, self.alpha, self.rho, self.saturated = "IDLE", 0.0, 0.0, False

    def plan(self, epoch, points):
        self.epoch, self.queue, self.seq, self.state = epoch, list(points), 0, "TRACKING"

    def step(self, dt):
        if self.state != "TRACKING":
            return None
        tx, ty = self.queue[self.seq]
        self.rho = math.hypot(tx - self.x, ty - self.y)
        self.alpha = _wrap(math.atan2(ty - self.y, tx - self.x) - self.theta)
        if self.rho < ARRIVAL_M:
            if self.seq == len(self.queue) - 1:
                self.state = "HOLD"
                return "arrived"
            self.seq += 1
            return None
        omega = K_HEADING * self.alpha
        self.saturated = abs(omega) > OMEGA_MAX_RAD_S
        omega = max(-OMEGA_MAX_RAD_S, min(OMEGA_MAX_RAD_S, omega))
        self.theta = _wrap(self.theta + omega * dt)
        self.x += self.speed * math.cos(self.theta) * dt
        self.y += self.speed * math.sin(self.theta) * dt
        return None


def _frame(frames, t, name, values, node=0):
    fid, data = proto.encode(name, values, node)
    frames.append(
        can.Message(
            timestamp=T0_S + t, arbitration_id=fid, data=data, is_extended_id=False, is_rx=False, channel="vcan0"
        )
    )


def write_run(folder, seed=7, clients_n=50, duration_s=12.0):
    """Write summary.json, trajectories.csv and bus.log into `folder`; returns its Path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = random.Random(seed)
    clients = [
        [round(rng.uniform(0, 3), 3), round(rng.uniform(0, 3), 3), round(rng.uniform(0.5, 1.5), 2)]
        for _ in range(clients_n)
    ]
    robots = [_Robot(rid, v, start) for rid, v, start, _ in ROBOTS]
    speeds = [r.speed for r in robots]
    sent = {r.id: [] for r in robots}
    events, h_rows, traj, frames = [], [], [], []
    first_plan = [spec[3] for spec in ROBOTS]
    planned = deployed_t = None
    epoch = 0
    for k in range(int(round(duration_s / DT_S)) + 1):
        t = k * DT_S
        ms = int(round(t * 1000))
        plan = None
        if k == 0:
            plan = first_plan
        elif k == int(round(REPLAN_S / DT_S)):
            finals = _improve(clients, [p[-1] for p in first_plan], speeds, rng)
            plan = [[((r.x + fx) / 2, (r.y + fy) / 2), (fx, fy)] for r, (fx, fy) in zip(robots, finals)]
        if plan is not None:
            epoch += 1
            events.append({"t": round(t, 3), "type": "plan", "id": None, "detail": f"epoch {epoch}"})
            for robot, points in zip(robots, plan):
                robot.plan(epoch, points)
                for seq, (x, y) in enumerate(points):
                    final = seq == len(points) - 1
                    sent[robot.id].append(
                        {
                            "t": round(t, 3),
                            "epoch": epoch,
                            "seq": seq,
                            "final": final,
                            "x": round(x, 3),
                            "y": round(y, 3),
                        }
                    )
                    _frame(
                        frames,
                        t,
                        "TSC_WAYPOINT",
                        {"PlanEpoch": epoch, "Seq": seq, "Final": int(final), "X_m": x, "Y_m": y},
                        robot.id,
                    )
                    _frame(
                        frames,
                        t + 0.001,
                        "TSC_WAYPOINT_ACK",
                        {"PlanEpoch": epoch, "Seq": seq, "Result": 0, "QueueDepth": seq + 1, "BadSignal": 0},
                        robot.id,
                    )
            planned = _mean_arrival_s(clients, [p[-1] for p in plan], speeds)
        for robot in robots:
            if robot.step(DT_S) == "arrived":
                events.append(
                    {"t": round(t, 3), "type": "arrived", "id": robot.id, "detail": f"epoch {robot.epoch} final"}
                )
        if deployed_t is None and all(r.state == "HOLD" for r in robots):
            deployed_t = round(t, 3)
        if ms % 100 == 0:
            _frame(
                frames,
                t,
                "TSC_HOST_HEARTBEAT",
                {
                    "PlanEpoch": epoch,
                    "Counter": (ms // 100) % 256,
                    "HostState": 3 if deployed_t is not None else 2,
                    "GoneNode": 0,
                    "Insecure": 0,
                },
            )
            for robot in robots:
                traj.append(
                    [f"{t:.2f}", robot.id, f"{robot.x:.4f}", f"{robot.y:.4f}", f"{robot.theta:.4f}", robot.state]
                )
                _frame(
                    frames,
                    t,
                    "TSC_POSE",
                    {"X_m": robot.x, "Y_m": robot.y, "Theta_rad": robot.theta, "Counter": (ms // 100) % 256},
                    robot.id,
                )
        if ms % 200 == 0:
            state = proto.message("TSC_STATUS").get_signal_by_name("State")
            for robot in robots:
                number = next(n for n, name in state.choices.items() if str(name) == robot.state)
                _frame(
                    frames,
                    t,
                    "TSC_STATUS",
                    {
                        "State": number,
                        "Saturated": int(robot.saturated),
                        "Detour": 0,
                        "BaseFault": 0,
                        "CanErrorPassive": 0,
                        "Seq": robot.seq,
                        "Final": int(robot.seq == len(robot.queue) - 1),
                        "QueueDepth": len(robot.queue) - robot.seq,
                        "Avoiding": 0,
                        "Blocked": 0,
                        "Alpha_rad": robot.alpha,
                        "Rho_m": min(robot.rho, 65.535),
                        "Radius_m": 0.18,
                    },
                    robot.id,
                )
        if ms % 500 == 0:
            h_rows.append(
                [
                    round(t, 2),
                    round(_mean_arrival_s(clients, [(r.x, r.y) for r in robots], speeds), 4),
                    round(planned, 4),
                ]
            )
    log = can.CanutilsLogWriter(str(folder / "bus.log"), channel="vcan0")
    for msg in sorted(frames, key=lambda m: m.timestamp):
        log.on_message_received(msg)
    log.stop()
    finals = [(r.x, r.y) for r in robots]
    assignment = [
        robots[min(range(len(robots)), key=lambda i: math.hypot(x - finals[i][0], y - finals[i][1]) / speeds[i])].id
        for x, y, _ in clients
    ]
    summary = {
        "scenario": "fixture-fig6",
        "mode": "direct",
        "method": "paper",
        "speedup": 1.0,
        "clients": clients,
        "assignment": assignment,
        "robots": [
            {
                "id": r.id,
                "speed": r.speed,
                "start": list(spec[2]),
                "final": [round(r.x, 4), round(r.y, 4), round(r.theta, 4)],
                "clients": assignment.count(r.id),
                "waypoints": sent[r.id],
            }
            for spec, r in zip(ROBOTS, robots)
        ],
        "H": h_rows,
        "deployment_time_s": deployed_t if deployed_t is not None else duration_s,
        "events": events,
    }
    (folder / "summary.json").write_text(json.dumps(summary, indent=1))
    with open(folder / "trajectories.csv", "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(["t", "id", "x", "y", "theta", "state"])
        writer.writerows(traj)
    return folder


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python tests/python/runfixture.py OUT_DIR")
    print(write_run(sys.argv[1]))
