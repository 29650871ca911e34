"""tsc-plot: a PNG in the style of the paper's Fig. 4 and 6 from a run or a bus log.

Panels: (a) trajectories per robot with the clients coloured by the robot serving them, the
start (triangle) and final pose (dot with a heading tick) of each robot, its footprint (a
circle of its radius) at the final pose and, faded, at the start, the waypoints sent, and the
closest approach of two robots (both footprints where they were then, the distance in a
label); (b) alpha over time per robot (Fig. 4c); (c) H over time, measured and planned
(Fig. 4d, 6c). A panel without data is left out; the PNG has exactly the pixel size asked.

Inputs: a dispatcher run folder or its summary.json (trajectories.csv, truth.csv and bus.log
next to it are used when present: paths, true poses, and alpha from TSC_STATUS), or a bus
log alone (.log, .asc, .blf, candump -L text): poses, alpha, waypoints and radii, no clients
and no H. Footprint radii: the summary's `radius_m`, else TSC_STATUS Radius_m, else a
Kobuki's 0.177 m. Closest approach: the summary's `min_separation` (the robots placed from
truth.csv when it is ground truth, else from their paths), else computed from the paths.
Times: summary times as written; bus-log times from the log's first frame.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from . import cli, log, separation

COLORS = ["red", "blue", "green", "black", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
START_COLOR = "gold"  # the paper's yellow start triangles

Pose = tuple[float, ...]  # (x, y) or (x, y, theta)


@dataclass
class Track:
    """One robot's data, whatever the source had."""

    id: int
    speed: float | None = None
    start: Pose | None = None  # (x, y, theta)
    final: Pose | None = None
    clients: int | None = None
    path: list[tuple[float, float, float, float]] = field(default_factory=list)  # (t, x, y, theta)
    alpha: list[tuple[float, float]] = field(default_factory=list)  # (t, alpha_rad)
    waypoints: list[tuple[float, float, bool, float, float]] = field(default_factory=list)  # (epoch, seq, final, x, y)
    radius_m: float | None = None  # footprint; None: not known (drawn as a Kobuki's)

    def first_pose(self) -> Pose | None:
        """The start pose, else the first of the path (None: neither known)."""
        return self.start or (self.path[0][1:] if self.path else None)

    def last_pose(self) -> Pose | None:
        """The final pose, else the last of the path (None: neither known)."""
        return self.final or (self.path[-1][1:] if self.path else None)

    def radius(self) -> float:
        """The footprint radius, a Kobuki's where not known."""
        return self.radius_m if self.radius_m is not None else separation.DEFAULT_RADIUS_M

    def position_track(self) -> separation.Track:
        """The path as a separation.Track (t, x, y)."""
        return separation.Track.of([p[:3] for p in self.path])


@dataclass
class Closest:
    """The closest approach of two robots, as the run reports it or as computed from paths."""

    pair: tuple[int, int]
    t: float
    distance_m: float
    positions: tuple[tuple[float, float], tuple[float, float]]  # of pair[0] and pair[1] at t
    source: str  # what the positions are: "ground truth", "measured poses", "paths"


@dataclass
class Run:
    """What one figure shows: the tracks by robot id, clients, assignment and H."""

    title: str
    tracks: dict[int, Track] = field(default_factory=dict)  # id -> Track
    clients: list[tuple[float, ...]] = field(default_factory=list)  # (x, y) or (x, y, w)
    assignment: list[int] = field(default_factory=list)  # robot id per client
    H: list[tuple[Any, ...]] = field(default_factory=list)  # (t_s, measured_s[, planned_s or None])
    skipped: int = 0  # bus-log frames not decoded (unknown or refused)
    closest: Closest | None = None  # None: computed from the paths when drawn

    def track(self, rid: int) -> Track:
        """The track of robot `rid`, created on first use."""
        if rid not in self.tracks:
            self.tracks[rid] = Track(rid)
        return self.tracks[rid]


def load_bus_log(path: str | Path, run: Run | None = None, paths: bool = True, time_scale: float = 1.0) -> Run:
    """Fill `run` (a new one if None) from a bus log: TSC_POSE paths (if `paths`), TSC_STATUS
    alpha, TSC_WAYPOINT waypoints (if the run has none), TSC_ROBOT_HEARTBEAT speed.
    Times count from the log's first frame, times time_scale (a dispatcher run's speed-up,
    so that wall-clock stamps line up with its simulated seconds)."""
    run = run if run is not None else Run(Path(path).name)
    had_waypoints = any(t.waypoints for t in run.tracks.values())
    t0: float | None = None
    for msg in log.read(path):
        name, node, values, error = log.decode_frame(msg)
        if error or node is None:
            run.skipped += 1
            continue
        t0 = msg.timestamp if t0 is None else t0
        t = (msg.timestamp - t0) * time_scale
        if name == "TSC_POSE" and paths:
            run.track(node).path.append((t, values["X_m"], values["Y_m"], values["Theta_rad"]))
        elif name == "TSC_STATUS":
            run.track(node).alpha.append((t, values["Alpha_rad"]))
            if "Radius_m" in values and run.track(node).radius_m is None:
                run.track(node).radius_m = values["Radius_m"]
        elif name == "TSC_WAYPOINT" and not had_waypoints:
            run.track(node).waypoints.append(
                (values["PlanEpoch"], values["Seq"], bool(values["Final"]), values["X_m"], values["Y_m"])
            )
        elif name == "TSC_ROBOT_HEARTBEAT" and run.track(node).speed is None:
            run.track(node).speed = values["Speed_m_s"]
    return run


def load_summary(path: str | Path) -> Run:
    """A Run from summary.json (or the run folder holding it) and its siblings."""
    path = Path(path)
    folder, summary_path = (path, path / "summary.json") if path.is_dir() else (path.parent, path)
    s = json.loads(summary_path.read_text())
    title = f"{s.get('scenario', folder.name)}: {s.get('mode', '?')} mode, method {s.get('method', '?')}"
    if s.get("speedup") is not None:
        title += f", speedup {s['speedup']:g}x"
    if s.get("deployment_time_s") is not None:
        title += f", deployed in {s['deployment_time_s']:.1f} s"
    run = Run(
        title,
        clients=[tuple(c) for c in s.get("clients", [])],
        assignment=list(s.get("assignment", [])),
        H=[tuple(h) for h in s.get("H", [])],
    )
    for r in s.get("robots", []):
        track = run.track(int(r["id"]))
        track.speed, track.clients, track.radius_m = r.get("speed"), r.get("clients"), r.get("radius_m")
        track.start = tuple(r["start"]) if r.get("start") else None
        track.final = tuple(r["final"]) if r.get("final") else None
        track.waypoints = [(w["epoch"], w["seq"], bool(w["final"]), w["x"], w["y"]) for w in r.get("waypoints", [])]
    traj = folder / "trajectories.csv"
    if traj.exists():
        with open(traj, newline="") as f:
            for row in csv.DictReader(f):
                run.track(int(row["id"])).path.append(
                    (float(row["t"]), float(row["x"]), float(row["y"]), float(row["theta"]))
                )
    bus_log = folder / "bus.log"
    if bus_log.exists():
        load_bus_log(bus_log, run, paths=not traj.exists(), time_scale=float(s.get("speedup") or 1.0))
    run.closest = _reported_closest(s, run, folder / "truth.csv")
    return run


def _reported_closest(s: dict[str, Any], run: Run, truth_path: Path) -> Closest | None:
    """The summary's closest approach, each robot placed where it was at that time: from the
    true poses when the summary's figure is ground truth and truth.csv is there, else from
    the paths. None when the summary has none (it is then computed from the paths)."""
    c, d = s.get("min_separation"), s.get("min_separation_m")
    if not c or d is None:
        return None
    a, b = (int(i) for i in c["pair"])
    t = float(c.get("t", c.get("t_s", 0.0)))
    source = c.get("source", "measured poses")
    if source == "ground truth" and truth_path.exists():
        tracks = separation.read_run_tracks(truth_path)
    else:
        tracks = {rid: tr.position_track() for rid, tr in run.tracks.items() if tr.path}
    if a not in tracks or b not in tracks:
        return None
    return Closest((a, b), t, float(d), (tracks[a].at(t), tracks[b].at(t)), source)


def closest_of(run: Run) -> Closest | None:
    """The run's closest approach: as reported, else computed from the robots' paths (None
    with fewer than two paths)."""
    if run.closest is not None:
        return run.closest
    tracks = {rid: tr.position_track() for rid, tr in run.tracks.items() if tr.path}
    got = separation.closest(tracks)
    if got is None:
        return None
    return Closest(got.pair, got.t, got.distance_m, got.positions, "paths")


def load(path: str | Path) -> Run:
    """A Run from a run folder, a summary.json, or a bus log."""
    path = Path(path)
    if path.is_dir() or path.suffix.lower() == ".json":
        return load_summary(path)
    return load_bus_log(path)


def _colors(run: Run) -> dict[int, str]:
    return {rid: COLORS[i % len(COLORS)] for i, rid in enumerate(sorted(run.tracks))}


def _label(track: Track) -> str:
    parts = [f"robot {track.id}"]
    if track.speed is not None:
        parts.append(f"{track.speed:g} m/s")
    if track.clients is not None:
        parts.append(f"{track.clients} clients")
    return ", ".join(parts)


def _trajectories(ax: Axes, run: Run, colors: dict[int, str]) -> None:
    if run.clients:
        xs, ys, ws = zip(*[(c[0], c[1], c[2] if len(c) > 2 else 1.0) for c in run.clients])
        top = max(ws) or 1.0
        served: list[int | None] = (
            [*run.assignment] if len(run.assignment) == len(run.clients) else [None] * len(run.clients)
        )
        ax.scatter(
            xs,
            ys,
            s=[8 + 22 * w / top for w in ws],
            c=["lightgray" if r is None else colors.get(r, "lightgray") for r in served],
            alpha=0.55,
            linewidths=0,
            zorder=1,
        )
    size = 0.04 * _extent(run)
    for rid, track in sorted(run.tracks.items()):
        color = colors[rid]
        if track.path:
            ax.plot(
                [p[1] for p in track.path],
                [p[2] for p in track.path],
                color=color,
                lw=1.5,
                label=_label(track),
                zorder=2,
            )
        else:
            ax.plot([], [], color=color, label=_label(track))
        if track.waypoints:
            last = max(w[0] for w in track.waypoints)
            for epoch, _, final, x, y in track.waypoints:
                ax.plot(
                    x,
                    y,
                    marker="*" if final else "x",
                    ms=9 if final else 6,
                    color=color,
                    alpha=1.0 if epoch == last else 0.35,
                    ls="none",
                    zorder=3,
                )
        start, end = track.first_pose(), track.last_pose()
        if start:
            ax.add_patch(
                Circle(
                    (start[0], start[1]),
                    track.radius(),
                    fill=False,
                    ec=color,
                    lw=0.8,
                    ls="--",
                    alpha=0.45,
                    zorder=2,
                    gid=f"footprint-start-{rid}",
                )
            )
            ax.plot(start[0], start[1], marker="^", ms=11, color=START_COLOR, mec="black", ls="none", zorder=4)
        if end:
            ax.add_patch(
                Circle(
                    (end[0], end[1]),
                    track.radius(),
                    fc=color,
                    ec=color,
                    alpha=0.25,
                    lw=1.2,
                    zorder=2,
                    gid=f"footprint-final-{rid}",
                )
            )
            ax.plot(end[0], end[1], marker="o", ms=8, color=color, mec="black", ls="none", zorder=4)
            if len(end) > 2:
                ax.plot(
                    [end[0], end[0] + size * math.cos(end[2])],
                    [end[1], end[1] + size * math.sin(end[2])],
                    color="black",
                    lw=1.5,
                    zorder=5,
                )
    _closest(ax, run)
    ax.plot([], [], marker="^", color=START_COLOR, mec="black", ls="none", label="start")
    ax.plot([], [], marker="o", ms=10, color="lightgray", alpha=0.6, ls="none", label="footprint")
    ax.plot([], [], marker="o", color="white", mec="black", ls="none", label="final pose")
    ax.plot([], [], marker="x", color="gray", ls="none", label="waypoint (* final)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("(a) trajectories and clients")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small" if len(run.tracks) <= 4 else "x-small", loc="best", framealpha=0.6)


def _closest(ax: Axes, run: Run) -> None:
    """Both footprints at the closest approach (dotted), their centres joined, and a label."""
    c = closest_of(run)
    if c is None:
        return
    for rid, (x, y) in zip(c.pair, c.positions):
        ax.add_patch(
            Circle(
                (x, y), run.track(rid).radius(), fill=False, ec="black", lw=1.0, ls=":", zorder=6, gid=f"closest-{rid}"
            )
        )
    (xa, ya), (xb, yb) = c.positions
    ax.plot(
        [xa, xb], [ya, yb], color="black", lw=1.0, zorder=6, gid="closest-line", label=f"closest approach ({c.source})"
    )
    ax.annotate(
        closest_label(c),
        ((xa + xb) / 2, (ya + yb) / 2),
        xytext=(12, 12),
        textcoords="offset points",
        fontsize="small",
        zorder=7,
        gid="closest-label",
        bbox=dict(boxstyle="round", fc="white", ec="black", alpha=0.85),
        arrowprops=dict(arrowstyle="-", color="black", lw=0.8),
    )


def closest_label(c: Closest) -> str:
    """The closest-approach label: distance, pair and time."""
    return f"closest {c.distance_m:.3f} m\nrobots {c.pair[0]} and {c.pair[1]}, t = {c.t:.1f} s"


def _extent(run: Run) -> float:
    xs = [c[0] for c in run.clients] + [p[1] for t in run.tracks.values() for p in t.path]
    ys = [c[1] for c in run.clients] + [p[2] for t in run.tracks.values() for p in t.path]
    if not xs:
        return 1.0
    return max(max(xs) - min(xs), max(ys) - min(ys), 0.1)


def _alpha(ax: Axes, run: Run, colors: dict[int, str], letter: str) -> None:
    for rid, track in sorted(run.tracks.items()):
        if track.alpha:
            ax.step(
                [a[0] for a in track.alpha],
                [a[1] for a in track.alpha],
                where="post",
                color=colors[rid],
                lw=1.2,
                label=f"robot {rid}",
            )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("alpha [rad]")
    ax.set_title(f"({letter}) heading error alpha")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")


def _h(ax: Axes, run: Run, letter: str) -> None:
    """Like the paper's Fig. 4d and 6c: the mean time to reach a client, H / total weight."""
    total = sum(c[2] if len(c) > 2 else 1.0 for c in run.clients) or 1.0
    t = [h[0] for h in run.H]
    ax.plot(t, [h[1] / total for h in run.H], color="black", lw=1.5, label="measured")
    if all(len(h) > 2 and h[2] is not None for h in run.H):
        ax.step(t, [h[2] / total for h in run.H], where="post", color="tab:red", lw=1.2, ls="--", label="planned")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("H / total client weight [s]" if run.clients else "H [s]")
    ax.set_title(f"({letter}) mean time to reach a client")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")


def figure(run: Run, size_px: tuple[int, int] = (1500, 500), dpi: int = 100) -> Figure:
    """The figure of `run`, size_px (width, height) pixels at dpi, on an Agg canvas."""
    width, height = size_px
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    panels = ["traj"]
    if any(t.alpha for t in run.tracks.values()):
        panels.append("alpha")
    if run.H:
        panels.append("H")
    ratios = [1.3] + [1.0] * (len(panels) - 1)
    axes = fig.subplots(1, len(panels), gridspec_kw={"width_ratios": ratios}, squeeze=False)[0]
    colors = _colors(run)
    letters = iter("bc")
    for ax, panel in zip(axes, panels):
        if panel == "traj":
            _trajectories(ax, run, colors)
        elif panel == "alpha":
            _alpha(ax, run, colors, next(letters))
        else:
            _h(ax, run, next(letters))
    fig.suptitle(run.title)
    fig.tight_layout()
    return fig


def plot(run: Run, out: str | Path, size_px: tuple[int, int] = (1500, 500), dpi: int = 100) -> str | Path:
    """Write the PNG of `run` to `out`, exactly size_px (width, height) pixels. Returns out."""
    figure(run, size_px, dpi).savefig(out, format="png", dpi=dpi)
    return out


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not WIDTHxHEIGHT: {text!r}") from None
    if w < 100 or h < 100:
        raise argparse.ArgumentTypeError("at least 100x100 pixels")
    return w, h


def main(argv: Sequence[str] | None = None) -> int:
    cli.use_dbc_arg(argv)
    parser = argparse.ArgumentParser(prog="tsc-plot", description=__doc__.split("\n")[0])
    parser.add_argument("input", help="run folder, summary.json, or bus log (.log/.asc/.blf/candump text, - = stdin)")
    parser.add_argument("-o", "--output", help="PNG to write (default: plot.png in a run folder, else INPUT.png)")
    parser.add_argument("--size", type=_size, default=(1500, 500), metavar="WxH", help="pixels (default 1500x500)")
    parser.add_argument("--dpi", type=cli.positive_int, default=100)
    parser.add_argument("--title", help="figure title (default from the input)")
    cli.add_dbc_arg(parser)
    ns = parser.parse_args(argv)
    src = Path(ns.input)
    if ns.input == "-" and not ns.output:
        parser.error("reading stdin: give -o PNG")
    if not src.exists() and ns.input != "-":
        parser.error(f"{src}: no such file or folder")
    try:
        run = load(src)
    except (log.LogError, OSError, ValueError, KeyError) as err:
        cli.die(str(err) if isinstance(err, log.LogError) else f"{src}: cannot read the run: {err}", 2)
    if ns.title:
        run.title = ns.title
    out = ns.output or (src / "plot.png" if src.is_dir() else src.with_suffix(".png"))
    try:
        plot(run, out, ns.size, ns.dpi)
    except OSError as err:
        cli.die(f"cannot write {out}: {err.strerror or err}", 1)
    if run.skipped:
        print(f"tsc-plot: {run.skipped} frames not decoded (unknown or refused), left out", file=sys.stderr)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
