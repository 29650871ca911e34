"""The demo's table: one line per run from its summary.json, with tsc-plan's H for the same
method and inputs (computed offline from the start poses) beside the H the fleet reached.

    python tests/demo/table.py OUT_DIR RUN...
"""
import json
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "tests" / "demo" / "scenarios"
SCENARIO_OF = {"fig4-direct": "fig4", "fig4-paper": "fig4", "fig6-kobuki": "fig6"}


def offline_H(scenario, method):
    out = subprocess.run([str(ROOT / "build" / "host" / "tsc-plan"), "--clients", str(SCEN / f"{scenario}-clients.csv"),
                          "--robots", str(SCEN / f"{scenario}-robots.csv"), "--method", method],
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out)["H"]


def overruns(run_dir):
    log = run_dir / "robots.log"
    text = log.read_text() if log.exists() else ""
    return sum(int(n) for n in re.findall(r"(\d+) loop overruns", text))


def main(argv):
    out = Path(argv[1])
    print("%-12s %-6s %-6s %10s %10s %10s %8s %9s  %s" % ("run", "mode", "method", "deploy [s]", "H [s]",
                                                            "tsc-plan", "mean [s]", "overruns",
                                                            "clients per robot (id@speed: n)"))
    for run in argv[2:]:
        s = json.loads((out / run / "summary.json").read_text())
        per_robot = "  ".join("%d@%.2f: %d" % (r["id"], r["speed"], r["clients"])
                              for r in sorted(s["robots"], key=lambda r: r["id"]))
        print("%-12s %-6s %-6s %10.1f %10.2f %10.2f %8.3f %9d  %s" % (
            run, s["mode"], s["method"], s["deployment_time_s"], s["H_final_s"],
            offline_H(SCENARIO_OF[run], s["method"]), s["mean_arrival_s"], overruns(out / run), per_robot))
    print("deploy: simulated seconds from the first waypoint to the fleet holding its converged plan; "
          "H at the final measured poses; mean = H / total client weight")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
