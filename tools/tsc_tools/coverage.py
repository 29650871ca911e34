"""The coverage cost seen from outside the dispatcher: clients, assignment, H, mean arrival time.

H(P) = sum_j w_j min_i |x_j - p_i| / lambda_i (seconds), the cost tsc-plan minimises
(host/README.md); a client is served by the robot that reaches it first (ties: the lowest
robot in the order given). The mean arrival time is H / sum_j w_j, the weighted mean.
Clients files are tsc-plan's CSV (header `x,y` or `x,y,w`); a bad file raises ClientsError
naming FILE:LINE, the field and why, as tsc-plan does.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

Client = tuple[float, float, float]


class ClientsError(ValueError):
    """A clients file that cannot be used; the text says where and why."""


def read_clients(path: str | Path) -> list[Client]:
    """(x, y, w) of every client in a tsc-plan clients CSV; w is 1 where the file has none."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            lines = f.read().splitlines()
    except (OSError, UnicodeDecodeError) as err:
        raise ClientsError(f"{path}: cannot read: {getattr(err, 'strerror', None) or err}") from None
    if not lines:
        raise ClientsError(f"{path}:1: empty file (expected a header 'x,y' or 'x,y,w')")
    header = [h.strip() for h in lines[0].split(",")]
    if header not in (["x", "y"], ["x", "y", "w"]):
        raise ClientsError(f"{path}:1: header {lines[0]!r}: expected 'x,y' or 'x,y,w'")
    clients: list[Client] = []
    for number, row in enumerate(csv.reader(lines[1:]), start=2):
        if len(row) != len(header):
            raise ClientsError(f"{path}:{number}: {len(row)} fields, expected {len(header)} ({','.join(header)})")
        values = []
        for name, text in zip(header, row):
            try:
                value = float(text)
            except ValueError:
                raise ClientsError(f"{path}:{number}: field '{name}': not a number: {text!r}") from None
            if not math.isfinite(value):
                raise ClientsError(f"{path}:{number}: field '{name}': not finite: {text!r}")
            values.append(value)
        if len(values) == 3 and values[2] <= 0:
            raise ClientsError(f"{path}:{number}: field 'w': weight must be > 0, got {values[2]:g}")
        clients.append((values[0], values[1], values[2] if len(values) == 3 else 1.0))
    if not clients:
        raise ClientsError(f"{path}:2: no clients after the header")
    return clients


def assign(
    clients: Sequence[Client], poses: Sequence[tuple[float, float]], speeds_m_s: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """(index of the serving robot, arrival time in s) per client. Needs >= 1 robot, speeds > 0."""
    c = np.asarray(clients, dtype=float).reshape(-1, 3)
    p = np.asarray(poses, dtype=float).reshape(-1, 2)
    v = np.asarray(speeds_m_s, dtype=float)
    times = np.hypot(c[:, None, 0] - p[None, :, 0], c[:, None, 1] - p[None, :, 1]) / v[None, :]
    best = np.argmin(times, axis=1)
    return best, times[np.arange(len(c)), best]


def cost(clients: Sequence[Client], poses: Sequence[tuple[float, float]], speeds_m_s: Sequence[float]) -> float:
    """H in seconds: the weighted sum of every client's arrival time."""
    _, times = assign(clients, poses, speeds_m_s)
    return float(np.dot(np.asarray(clients, dtype=float).reshape(-1, 3)[:, 2], times))


def mean_arrival_s(H_s: float, clients: Sequence[Client]) -> float:
    """H over the total client weight."""
    return H_s / sum(w for _, _, w in clients)
