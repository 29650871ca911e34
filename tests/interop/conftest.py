"""The demo pipeline's runs, read by tools that are not ours (make test-interop).

`make test-interop` first runs tests/demo/demo_runs.sh (the three runs `make demo` makes: SIL
robots and tsc-dispatch on vcan) into out/test-interop/demo, then these tests read the
bus.log and summary.json of every run. TSC_INTEROP_RUNS points elsewhere (e.g. out/demo)."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUNS_DIR = Path(os.environ.get("TSC_INTEROP_RUNS", ROOT / "out" / "test-interop" / "demo"))
RUNS = ("fig4-direct", "fig4-paper", "fig6-kobuki")
SCENARIO_OF = {"fig4-direct": "fig4", "fig4-paper": "fig4", "fig6-kobuki": "fig6"}
FLEET_DBC = ROOT / "proto" / "tsc_fleet.dbc"


def run_dir(name):
    d = RUNS_DIR / name
    assert (d / "bus.log").is_file(), f"{d}/bus.log is missing: run 'make test-interop' (or set TSC_INTEROP_RUNS)"
    return d


@pytest.fixture(params=RUNS)
def run(request):
    return run_dir(request.param)
