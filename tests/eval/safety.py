"""The safety run of the evaluation: seeded deployments through tsc-sim, each with avoidance
on (the default: footprints + 0.05 m margin) and with --separation-m 0 (the paper's
behaviour, no avoidance), and tsc-plan --method global from the same starts.

Per setting it reports contacts, the closest approach minus the contact distance, the share
deployed, the mean deployment time against the --separation-m 0 runs, the final H against
tsc-plan's, and the interventions per deployment; `check` holds them to the bars
(`BARS`). eval.py runs it (make eval: FULL_RUNS per setting; make bench-eval: QUICK_RUNS)
and writes the tables; the runs go through a process pool (one worker per CPU by default).

Instances (`instance`): seed s of a setting draws, each from its own stream
`random.Random(f"<what>:<s>")` (Python's string seeding, the same on every platform):
clients uniform in the square; random starts uniform at least START_WALL_M inside the
square and START_GAP_M apart (rejection sampling); the Kobuki speeds of `k8` uniform in
[0.1, 0.3] m/s (rounded to mm/s) and its headings uniform. The other settings use the
paper's starts, speeds and heading pi/4. Every robot has the default footprint (a Kobuki's,
0.177 m), so the contact distance is 0.354 m and the bar 0.379 m for every pair.
"""
import csv
import json
import math
import random
import shutil
import subprocess
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

START_GAP_M = 0.6    # least centre distance between two random starts (footprints 0.354 m apart + room)
START_WALL_M = 0.3   # random starts this far inside the square at least
FULL_RUNS = 100
QUICK_RUNS = 4
SEED0 = 1            # instance k of a tuned setting uses seed SEED0 + k
UNSEEN_SEED0 = 1001  # the check setting: seeds disjoint from the tuned ones

# The bars every setting is held to (avoidance on).
CLEARANCE_MIN_M = 0.025   # centre distance >= r_i + r_j + this (half the default margin)
DEPLOYED_MIN = 1.0        # share of deployments that deploy
H_RATIO_MAX = 1.01        # final H / tsc-plan --method global, every deployment
TIME_RATIO_MAX = 1.3      # mean deployment time / the --separation-m 0 runs' mean
BARS = (f"no centre distance below r_i + r_j + {CLEARANCE_MIN_M} m; {DEPLOYED_MIN:.0%} deployed; final H within "
        f"{H_RATIO_MAX - 1:.0%} of tsc-plan --method global in every deployment; mean deployment time at most "
        f"{TIME_RATIO_MAX}x the --separation-m 0 runs'")

FIG4_STARTS = [(1.0, 2.0), (0.5, 1.5), (1.5, 0.5), (0.5, 0.5)]
FIG6_STARTS = [(0.15, 0.75), (0.36, 0.05)]
PAPER_HEADING_RAD = math.pi / 4


@dataclass(frozen=True)
class Setting:
    name: str
    title: str
    clients: int
    size_m: float
    robots: int
    profile: str                        # tsc-sim --profile
    speeds: Optional[Sequence[float]]   # None: uniform in SPEED_RANGE (k8)
    starts: Optional[Sequence[Tuple[float, float]]]  # None: random
    seed0: int = SEED0


K8_SPEEDS_M_S = (0.1, 0.3)
SETTINGS = [
    Setting("fig4", "Fig. 4, the paper's starts", 200, 10.0, 4, "unicycle", (0.5, 0.6, 0.7, 0.8), FIG4_STARTS),
    Setting("fig4-random", "Fig. 4, random starts", 200, 10.0, 4, "unicycle", (0.5, 0.6, 0.7, 0.8), None),
    Setting("fig6", "Fig. 6, the paper's starts", 50, 3.0, 2, "kobuki", (0.15, 0.2), FIG6_STARTS),
    Setting("k8", "8 Kobukis, random starts, 5 m x 5 m", 120, 5.0, 8, "kobuki", None, None),
]
CHECK = Setting("k8-unseen", "8 Kobukis as k8, seeds never tuned for", 120, 5.0, 8, "kobuki", None, None,
                seed0=UNSEEN_SEED0)


@dataclass(frozen=True)
class Instance:
    clients: List[Tuple[float, float]]
    robots: List[Tuple[int, float, float, float, float]]  # id, x, y, theta, speed


def instance(s: Setting, seed: int) -> Instance:
    """Seed `seed` of setting `s` (see the module doc for the draws)."""
    rc = random.Random(f"clients:{seed}")
    clients = [(rc.uniform(0, s.size_m), rc.uniform(0, s.size_m)) for _ in range(s.clients)]
    if s.starts is not None:
        starts = list(s.starts)
    else:
        rs = random.Random(f"starts:{seed}")
        starts = []
        for _ in range(100000):
            p = (rs.uniform(START_WALL_M, s.size_m - START_WALL_M), rs.uniform(START_WALL_M, s.size_m - START_WALL_M))
            if all(math.dist(p, q) >= START_GAP_M for q in starts):
                starts.append(p)
                if len(starts) == s.robots:
                    break
        if len(starts) != s.robots:
            raise ValueError(f"{s.name} seed {seed}: no room for {s.robots} starts {START_GAP_M} m apart")
    if s.speeds is not None:
        speeds, headings = list(s.speeds), [PAPER_HEADING_RAD] * s.robots
    else:
        rv = random.Random(f"speeds:{seed}")
        speeds = [round(rv.uniform(*K8_SPEEDS_M_S), 3) for _ in range(s.robots)]
        headings = [rv.uniform(-math.pi, math.pi) for _ in range(s.robots)]
    return Instance(clients, [(i + 1, x, y, th, v) for i, ((x, y), th, v) in enumerate(zip(starts, headings, speeds))])


def write_instance(inst: Instance, folder: Path) -> Tuple[Path, Path]:
    """clients.csv and robots.csv (tsc-sim's and tsc-plan's formats) in folder."""
    folder.mkdir(parents=True, exist_ok=True)
    clients, robots = folder / "clients.csv", folder / "robots.csv"
    clients.write_text("x,y\n" + "".join(f"{x:.4f},{y:.4f}\n" for x, y in inst.clients))
    robots.write_text("id,x,y,theta,speed\n" + "".join(f"{i},{x:.4f},{y:.4f},{th:.4f},{v:g}\n"
                                                       for i, x, y, th, v in inst.robots))
    return clients, robots


class RunError(RuntimeError):
    """A program of the run failed for another reason than not deploying."""


def sim_argv(build: Path, s: Setting, clients: Path, robots: Path, out: Path, avoid: bool) -> List[str]:
    argv = [str(build / "host" / "tsc-sim"), "--clients", str(clients), "--robots", str(robots), "--profile",
            s.profile, "--out", str(out), "--quiet"]
    return argv + ([] if avoid else ["--separation-m", "0"])


def _num(v) -> float:
    return math.nan if v is None else float(v)


def _sim(argv: List[str], out: Path) -> Dict:
    p = subprocess.run(argv, capture_output=True, text=True)
    if p.returncode not in (0, 1):  # 1: not deployed, reported as such
        raise RunError(f"{' '.join(argv)}: exit {p.returncode}: {p.stderr.strip()}")
    sm = json.loads((out / "summary.json").read_text())
    robots = sm["robots"]
    closest = sm.get("min_separation") or {}
    return dict(
        deployed=int(bool(sm["deployed"]) and p.returncode == 0), time_s=_num(sm["deployment_time_s"]),
        H_s=_num(sm["H_final_s"]), closest_m=_num(sm["min_separation_m"]), contact_m=_num(closest.get("contact_m")),
        pair="-".join(str(i) for i in closest.get("pair", ())), closest_t_s=closest.get("t", math.nan),
        contacts=sm["contacts"],
        avoid_episodes=sum(r["avoid_episodes"] for r in robots), avoid_s=sum(r["avoid_s"] for r in robots),
        blocked_s=sum(r["blocked_s"] for r in robots), start_delays=sum(r["start_delays"] for r in robots),
        start_delay_s=sum(r["start_delay_s"] for r in robots), detours=sum(r["detours"] for r in robots),
        targets_moved=sum(r["targets_moved"] for r in robots), unresolved=sm["interventions"]["unresolved"])


FIELDS = ["setting", "seed", "plan_H_s"] + [f"{k}_{tag}" for tag in ("on", "off") for k in (
    "deployed", "time_s", "H_s", "closest_m", "contact_m", "pair", "closest_t_s", "contacts", "avoid_episodes",
    "avoid_s", "blocked_s", "start_delays", "start_delay_s", "detours", "targets_moved", "unresolved")]


def run_one(build: Path, s: Setting, seed: int, scratch: Path) -> Dict:
    """Both runs and tsc-plan of one instance (a row of FIELDS); its files are removed after."""
    folder = Path(tempfile.mkdtemp(prefix=f"{s.name}-{seed}-", dir=scratch))
    try:
        clients, robots = write_instance(instance(s, seed), folder)
        row = dict(setting=s.name, seed=seed)
        for tag, avoid in (("on", True), ("off", False)):
            out = folder / tag
            for k, v in _sim(sim_argv(build, s, clients, robots, out, avoid), out).items():
                row[f"{k}_{tag}"] = v
        plan = [str(build / "host" / "tsc-plan"), "--clients", str(clients), "--robots", str(robots), "--method",
                "global"]
        p = subprocess.run(plan, capture_output=True, text=True)
        if p.returncode != 0:
            raise RunError(f"{' '.join(plan)}: exit {p.returncode}: {p.stderr.strip()}")
        row["plan_H_s"] = json.loads(p.stdout)["H"]
        return row
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def run_all(build: Path, settings: Sequence[Setting], runs: int, scratch: Path, jobs: int, bar) -> List[Dict]:
    """Every instance of every setting, `jobs` at a time; bar: a tqdm-like progress bar."""
    scratch.mkdir(parents=True, exist_ok=True)
    work = [(s, s.seed0 + k) for s in settings for k in range(runs)]
    rows = []
    with ProcessPoolExecutor(max_workers=jobs) as ex:
        futures = [ex.submit(run_one, build, s, seed, scratch) for s, seed in work]
        for (s, seed), fut in zip(work, futures):
            rows.append(fut.result())
            bar.set_postfix_str(f"{s.name} seed {seed}")
            bar.update()
    return rows


def write_raw(rows: Iterable[Dict], path: Path) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


@dataclass
class Stats:
    """One setting's figures."""

    setting: Setting
    n: int
    contact_runs: Tuple[int, int]       # deployments with a contact: on, off
    contacts: Tuple[int, int]           # contacts in all: on, off
    clearance_min_m: Tuple[float, float]  # min over deployments of closest - contact: on, off
    clearance_mean_m: float             # mean over deployments (on)
    worst_seed: int                     # the on run with the least clearance
    deployed: Tuple[float, float]       # share deployed: on, off
    time_mean_s: Tuple[float, float]    # mean deployment time: on, off
    time_ratio: float                   # mean on / mean off
    time_ratio_max: float               # largest per-instance on / off
    H_ratio_max: float                  # final H / tsc-plan global, on
    H_ratio_mean: float
    per_deployment: Dict[str, float]    # mean per deployment (on): avoid episodes, start delays, ...

    def failures(self) -> List[str]:
        """Which bars this setting misses (empty: none)."""
        out = []
        if not self.clearance_min_m[0] >= CLEARANCE_MIN_M:
            out.append(f"closest approach {self.clearance_min_m[0]:+.3f} m from contact (seed {self.worst_seed}), "
                       f"bar +{CLEARANCE_MIN_M} m")
        if not self.deployed[0] >= DEPLOYED_MIN:
            out.append(f"{self.deployed[0]:.0%} deployed")
        if not self.H_ratio_max <= H_RATIO_MAX:
            out.append(f"final H up to {self.H_ratio_max:.4f}x tsc-plan global, bar {H_RATIO_MAX}x")
        if not self.time_ratio <= TIME_RATIO_MAX:
            out.append(f"mean deployment time {self.time_ratio:.3f}x the --separation-m 0 runs', bar {TIME_RATIO_MAX}x")
        return out


INTERVENTIONS = [("avoid_episodes", "avoid episodes"), ("avoid_s", "avoiding (robot-s)"),
                 ("start_delays", "start delays"), ("detours", "detours"), ("targets_moved", "targets moved"),
                 ("unresolved", "unresolved conflicts")]


def stats(s: Setting, rows: Sequence[Dict]) -> Stats:
    """The figures of setting s from its rows."""
    rows = [r for r in rows if r["setting"] == s.name]
    if not rows:
        raise ValueError(f"no runs of setting {s.name}")

    def col(key: str) -> np.ndarray:
        return np.array([float(r[key]) for r in rows])

    clear = {tag: col(f"closest_m_{tag}") - col(f"contact_m_{tag}") for tag in ("on", "off")}
    k = int(np.argmin(clear["on"]))
    return Stats(
        setting=s, n=len(rows),
        contact_runs=tuple(int(np.sum(col(f"contacts_{t}") > 0)) for t in ("on", "off")),
        contacts=tuple(int(col(f"contacts_{t}").sum()) for t in ("on", "off")),
        clearance_min_m=(float(clear["on"].min()), float(clear["off"].min())),
        clearance_mean_m=float(clear["on"].mean()), worst_seed=int(rows[k]["seed"]),
        deployed=tuple(float(col(f"deployed_{t}").mean()) for t in ("on", "off")),
        time_mean_s=tuple(float(col(f"time_s_{t}").mean()) for t in ("on", "off")),
        time_ratio=float(col("time_s_on").mean() / col("time_s_off").mean()),
        time_ratio_max=float(np.max(col("time_s_on") / col("time_s_off"))),
        H_ratio_max=float(np.max(col("H_s_on") / col("plan_H_s"))),
        H_ratio_mean=float(np.mean(col("H_s_on") / col("plan_H_s"))),
        per_deployment={key: float(col(f"{key}_on").mean()) for key, _ in INTERVENTIONS})


def rerun_worst(build: Path, st: Stats, folder: Path) -> Path:
    """The tightest instance of a setting again (runs are deterministic), kept in folder/on
    and folder/off for tsc-plot; returns folder/on."""
    clients, robots = write_instance(instance(st.setting, st.worst_seed), folder)
    for tag, avoid in (("on", True), ("off", False)):
        _sim(sim_argv(build, st.setting, clients, robots, folder / tag, avoid), folder / tag)
    return folder / "on"
