"""tests/fuzz/seed.py writes seeds for every fuzz target, with the message order of the
generated tsc_proto_messages[] (by frame id) taken from the DBC, so a new message does not
break it (it once held a hand-written list that TSC_AUTH outgrew)."""
import importlib.util
import subprocess
import sys
from pathlib import Path

import cantools

ROOT = Path(__file__).resolve().parents[2]
SEED = ROOT / "tests" / "fuzz" / "seed.py"


def test_seeds_for_every_target(tmp_path):
    r = subprocess.run([sys.executable, str(SEED), str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for target in ("fuzz_proto", "fuzz_node", "fuzz_kobuki", "fuzz_csv"):
        seeds = list((tmp_path / target).iterdir())
        assert len(seeds) >= 10, (target, len(seeds))
        assert all(p.stat().st_size > 0 for p in seeds)


def test_message_order_is_the_generated_one():
    spec = importlib.util.spec_from_file_location("seed", SEED)
    seed = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(seed)
    db = cantools.database.load_file(str(ROOT / "proto" / "tsc.dbc"))
    assert seed.MESSAGES == [m.name for m in sorted(db.messages, key=lambda m: m.frame_id)]
    assert "TSC_AUTH" in seed.MESSAGES
