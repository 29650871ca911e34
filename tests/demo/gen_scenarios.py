#!/usr/bin/env python3
"""Writes the demo and test scenarios (clients and robots CSVs) deterministically.

    python3 tests/demo/gen_scenarios.py [OUT_DIR]     (default: tests/demo/scenarios)

Standard library only; Python's Mersenne Twister gives the same numbers on every version,
so the committed CSVs are reproducible. Scenarios (the paper's Fig. 4 simulation and Fig. 6 experiment):
  fig4: 200 uniform clients in 10 m x 10 m (seed 4), 4 robots at the paper's start
        positions, speeds 0.5 0.6 0.7 0.8 m/s, heading pi/4 (the paper gives none).
  fig6: 50 uniform clients in 3 m x 3 m (seed 6), 2 robots at (0.15, 0.75) and
        (0.36, 0.05), speeds 0.15 and 0.2 m/s, heading pi/4.
  fig4-small: 60 clients of fig4's kind (seed 40), same robots: the short test scenario.
"""
import math
import random
import sys
from pathlib import Path

HEADING = round(math.pi / 4, 6)

SCENARIOS = {
    "fig4": dict(n=200, size=10.0, seed=4,
                 robots=[(1, 1.0, 2.0, 0.5), (2, 0.5, 1.5, 0.6), (3, 1.5, 0.5, 0.7), (4, 0.5, 0.5, 0.8)]),
    "fig4-small": dict(n=60, size=10.0, seed=40,
                       robots=[(1, 1.0, 2.0, 0.5), (2, 0.5, 1.5, 0.6), (3, 1.5, 0.5, 0.7), (4, 0.5, 0.5, 0.8)]),
    "fig6": dict(n=50, size=3.0, seed=6, robots=[(1, 0.15, 0.75, 0.15), (2, 0.36, 0.05, 0.2)]),
}


def write(out, name, sc):
    rng = random.Random(sc["seed"])
    with open(out / f"{name}-clients.csv", "w") as f:
        f.write("x,y\n")
        for _ in range(sc["n"]):
            f.write("%.4f,%.4f\n" % (rng.uniform(0, sc["size"]), rng.uniform(0, sc["size"])))
    with open(out / f"{name}-robots.csv", "w") as f:
        f.write("id,x,y,theta,speed\n")
        for rid, x, y, v in sc["robots"]:
            f.write("%d,%g,%g,%g,%g\n" % (rid, x, y, HEADING, v))


def main(argv):
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent / "scenarios"
    out.mkdir(parents=True, exist_ok=True)
    for name, sc in SCENARIOS.items():
        write(out, name, sc)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
