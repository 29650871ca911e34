"""The demo's table: one line per run from its summary.json, with tsc-plan's H for the same
method and inputs (computed offline from the start poses) beside the H the fleet reached, and
the closest approach of two robots. Fails (exit 1, naming the run, the pair and the time) if
any run's closest approach is below CLOSEST_MIN_M, as the dispatcher measured it from the
poses the robots sent, or as their own trajectory files (true poses) show it.

    python tests/demo/table.py OUT_DIR RUN...
"""
import csv
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Dict, List, Optional

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "tests" / "demo" / "scenarios"
SCENARIO_OF = {"fig4-direct": "fig4", "fig4-paper": "fig4", "fig6-kobuki": "fig6"}
# Two Kobuki footprints (2 x 0.177 m) and half the default 0.05 m margin, rounded up.
CLOSEST_MIN_M = 0.38

sys.path.insert(0, str(ROOT / "tools"))
from tsc_tools import separation  # noqa: E402


def offline_H(scenario: str, method: str) -> float:
    out = subprocess.run([str(ROOT / "build" / "host" / "tsc-plan"), "--clients", str(SCEN / f"{scenario}-clients.csv"),
                          "--robots", str(SCEN / f"{scenario}-robots.csv"), "--method", method],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)["H"]


def overruns(run_dir: Path) -> int:
    log = run_dir / "robots.log"
    text = log.read_text() if log.exists() else ""
    return sum(int(n) for n in re.findall(r"(\d+) loop overruns", text))


def radii(scenario: str) -> Dict[int, float]:
    """Footprint radius per robot: the scenario's radius_m column, else the robots' default."""
    with open(SCEN / f"{scenario}-robots.csv", newline="") as f:
        return {int(r["id"]): float(r.get("radius_m") or separation.DEFAULT_RADIUS_M) for r in csv.DictReader(f)}


def true_closest(run_dir: Path, ids: List[int], radius_m: Dict[int, float]) -> Optional[separation.Approach]:
    """The closest approach in the robots' own trajectory files (true poses, on one clock),
    None when the run folder does not have every robot's file."""
    files = {i: run_dir / f"robot{i}.csv" for i in ids}
    if not all(p.exists() for p in files.values()):
        return None
    return separation.closest(separation.read_robot_trajs(files), radius_m)


def main(argv: List[str]) -> int:
    out = Path(argv[1])
    print("%-12s %-6s %-6s %10s %10s %10s %8s %9s %12s %9s  %s" % (
        "run", "mode", "method", "deploy [s]", "H [s]", "tsc-plan", "mean [s]", "overruns", "closest [m]",
        "true [m]", "clients per robot (id@speed: n)"))
    failures = []
    for run in argv[2:]:
        s = json.loads((out / run / "summary.json").read_text())
        per_robot = "  ".join("%d@%.2f: %d" % (r["id"], r["speed"], r["clients"])
                              for r in sorted(s["robots"], key=lambda r: r["id"]))
        ms, d = s.get("min_separation"), s.get("min_separation_m")
        if ms is None or d is None:
            failures.append(f"{run}: summary.json has no closest approach (min_separation_m)")
            closest = "n/a"
        else:
            closest = "%.3f %d-%d" % (d, *ms["pair"])
            if d < CLOSEST_MIN_M:
                failures.append(f"{run}: robots {ms['pair'][0]} and {ms['pair'][1]} came within {d:.3f} m centre "
                                f"to centre at t = {ms.get('t', ms.get('t_s', 0.0)):.1f} s ({ms['source']})")
        scenario = SCENARIO_OF[run]
        truth = true_closest(out / run, [r["id"] for r in s["robots"]], radii(scenario))
        if truth is not None and truth.distance_m < CLOSEST_MIN_M:
            failures.append(f"{run}: robots {truth.pair[0]} and {truth.pair[1]} came within {truth.distance_m:.3f} m "
                            f"centre to centre (true poses in robot{truth.pair[0]}.csv and robot{truth.pair[1]}.csv)")
        print("%-12s %-6s %-6s %10.1f %10.2f %10.2f %8.3f %9d %12s %9s  %s" % (
            run, s["mode"], s["method"], s["deployment_time_s"], s["H_final_s"],
            offline_H(scenario, s["method"]), s["mean_arrival_s"], overruns(out / run), closest,
            "%.3f" % truth.distance_m if truth is not None else "-", per_robot))
    print("deploy: simulated seconds from the first waypoint to the fleet holding its converged plan; "
          "H at the final measured poses; mean = H / total client weight; closest: the smallest centre distance of two robots "
          "(and which), from the poses they sent (tsc-dispatch); true: the same from their true poses "
          f"(robot<id>.csv); both must be at least {CLOSEST_MIN_M} m")
    for f in failures:
        print(f"make demo: FAILED: {f}, below the {CLOSEST_MIN_M} m bar", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
