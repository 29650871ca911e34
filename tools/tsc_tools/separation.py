"""Closest approach between robots, from pose tracks on one clock, with their footprints.

A track is one robot's positions over time. Two tracks are compared at every sample time of
either one inside the span both cover, each track linearly interpolated there (a robot moves
on a straight line between two samples: at 20 Hz and 0.8 m/s that is within a millimetre of
its path on any turn the regulator makes). For a pair, the closest moment is the same
whether centre distance or clearance (distance minus both footprint radii) is minimised,
since the radii are constant; over several pairs they can differ when the radii do, so both
are reported.

Sources of tracks, each on a single clock:
- `trajectories.csv` of a run (tsc-dispatch --log, tsc-sim --out: the poses the robots sent,
  the dispatcher's time) and `truth.csv` of tsc-sim (true poses, simulated time):
  `read_run_tracks`.
- one `tsc-robot-sil --traj` file per robot (true poses): `read_robot_traj` lines them up on
  their `wall_s` column, the monotonic clock every process of a machine shares (each
  robot's own `t` starts at its start and pauses while it runs late, so it cannot).
Files that cannot be used raise SeparationError naming FILE:LINE and the field.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import numpy as np

DEFAULT_RADIUS_M = 0.177  # a Kobuki's footprint, the firmware's default


class SeparationError(ValueError):
    """A track file that cannot be used; the text says where and why."""


@dataclass(frozen=True)
class Track:
    """One robot's positions: t (s, increasing), x and y (m), as numpy arrays."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray

    @staticmethod
    def of(samples: Sequence[tuple[float, float, float]]) -> Track:
        """From (t, x, y) samples in any order; of equal times the last one is kept."""
        by_t: dict[float, tuple[float, float]] = {}
        for t, x, y in samples:
            by_t[float(t)] = (float(x), float(y))
        ts = sorted(by_t)
        return Track(np.array(ts), np.array([by_t[t][0] for t in ts]), np.array([by_t[t][1] for t in ts]))

    def at(self, t: float) -> tuple[float, float]:
        """Position at time t: linear between samples, the first or last outside them."""
        return float(np.interp(t, self.t, self.x)), float(np.interp(t, self.t, self.y))

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True)
class Approach:
    """The closest moment of one pair of robots."""

    pair: tuple[int, int]
    t: float
    distance_m: float  # centre to centre
    contact_m: float  # r_a + r_b: below it the footprints overlap
    positions: tuple[tuple[float, float], tuple[float, float]]  # of pair[0] and pair[1] at t

    @property
    def clearance_m(self) -> float:
        """Gap between the footprints (negative: they overlap)."""
        return self.distance_m - self.contact_m


def pair_approach(a: Track, b: Track) -> tuple[float, float, tuple[float, float], tuple[float, float]] | None:
    """(t, distance, position of a, position of b) at the closest moment of a and b, or None
    when their spans do not overlap or a track is empty."""
    if len(a) == 0 or len(b) == 0:
        return None
    lo, hi = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    if lo > hi:
        return None
    ts = np.union1d(a.t, b.t)
    ts = ts[(ts >= lo) & (ts <= hi)]
    if len(ts) == 0:
        ts = np.array([lo])
    xa, ya = np.interp(ts, a.t, a.x), np.interp(ts, a.t, a.y)
    xb, yb = np.interp(ts, b.t, b.x), np.interp(ts, b.t, b.y)
    d = np.hypot(xa - xb, ya - yb)
    k = int(np.argmin(d))
    return float(ts[k]), float(d[k]), (float(xa[k]), float(ya[k])), (float(xb[k]), float(yb[k]))


def approaches(tracks: Mapping[int, Track], radii_m: Mapping[int, float] | None = None) -> list[Approach]:
    """The closest moment of every pair of tracks that overlap in time, pairs (low id, high id).
    A robot missing from radii_m has DEFAULT_RADIUS_M."""
    radii_m = radii_m or {}
    out = []
    for ia, ib in combinations(sorted(tracks), 2):
        got = pair_approach(tracks[ia], tracks[ib])
        if got is not None:
            t, d, pa, pb = got
            contact = radii_m.get(ia, DEFAULT_RADIUS_M) + radii_m.get(ib, DEFAULT_RADIUS_M)
            out.append(Approach((ia, ib), t, d, contact, (pa, pb)))
    return out


def closest(tracks: Mapping[int, Track], radii_m: Mapping[int, float] | None = None) -> Approach | None:
    """The pair that came closest centre to centre (None with fewer than two tracks)."""
    return min(approaches(tracks, radii_m), key=lambda a: a.distance_m, default=None)


def tightest(tracks: Mapping[int, Track], radii_m: Mapping[int, float] | None = None) -> Approach | None:
    """The pair with the least clearance between footprints (None with fewer than two tracks)."""
    return min(approaches(tracks, radii_m), key=lambda a: a.clearance_m, default=None)


def _number(path: Path, line: int, name: str, text: str | None) -> float:
    try:
        v = float(text)  # type: ignore[arg-type]  # None is refused below (TypeError)
    except (TypeError, ValueError):
        raise SeparationError(f"{path}:{line}: field '{name}': not a number: {text!r}") from None
    if not math.isfinite(v):
        raise SeparationError(f"{path}:{line}: field '{name}': not finite: {text!r}")
    return v


def _rows(path: Path, need: Sequence[str]) -> Iterator[tuple[int, dict[str, str]]]:
    """(line number, row dict) of a CSV with at least the columns `need`."""
    try:
        f = open(path, newline="", encoding="utf-8")
    except OSError as err:
        raise SeparationError(f"{path}: cannot read: {err.strerror or err}") from None
    with f:
        reader = csv.DictReader(f)
        missing = [c for c in need if c not in (reader.fieldnames or [])]
        if missing:
            raise SeparationError(
                f"{path}:1: no column {', '.join(repr(c) for c in missing)} "
                f"(header {','.join(reader.fieldnames or [])!r})"
            )
        for row in reader:
            yield reader.line_num, row


def read_run_tracks(path: str | Path) -> dict[int, Track]:
    """Tracks by robot id from a run's `trajectories.csv` or `truth.csv` (columns t,id,x,y,...)."""
    path = Path(path)
    samples: dict[int, list[tuple[float, float, float]]] = {}
    for line, row in _rows(path, ("t", "id", "x", "y")):
        rid = _number(path, line, "id", row["id"])
        if rid != int(rid) or rid < 0:
            raise SeparationError(f"{path}:{line}: field 'id': not a node id: {row['id']!r}")
        t, x, y = (_number(path, line, k, row[k]) for k in ("t", "x", "y"))
        samples.setdefault(int(rid), []).append((t, x, y))
    return {rid: Track.of(s) for rid, s in samples.items()}


def read_robot_traj(path: str | Path) -> Track:
    """One tsc-robot-sil --traj file as a track on its wall_s clock (true poses)."""
    path = Path(path)
    return Track.of(
        [
            (
                _number(path, line, "wall_s", row["wall_s"]),
                _number(path, line, "x", row["x"]),
                _number(path, line, "y", row["y"]),
            )
            for line, row in _rows(path, ("wall_s", "x", "y"))
        ]
    )


def read_robot_trajs(paths: Mapping[int, str | Path]) -> dict[int, Track]:
    """read_robot_traj of every robot's file, by robot id."""
    return {rid: read_robot_traj(p) for rid, p in paths.items()}
