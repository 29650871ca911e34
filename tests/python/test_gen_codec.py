"""proto/gen_codec.py: the DBCs it refuses because a robot could not answer every frame."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "proto" / "tsc.dbc"
GEN = ROOT / "proto" / "gen_codec.py"


def generate(tmp_path: Path, text: str) -> subprocess.CompletedProcess:
    dbc = tmp_path / "t.dbc"
    dbc.write_text(text)
    return subprocess.run([sys.executable, str(GEN), str(dbc), str(tmp_path / "gen")],
                          capture_output=True, text=True)


def test_the_dbc_generates(tmp_path):
    p = generate(tmp_path, DBC.read_text())
    assert p.returncode == 0, p.stderr
    assert "TSC_ACK_SIG_BAD_SIGNAL" in (tmp_path / "gen" / "tsc_proto.h").read_text()


def test_a_bad_signal_range_short_of_the_largest_command_is_refused(tmp_path):
    # TSC_CONFIG has 17 signals: a nack of its last one must be encodable
    text = DBC.read_text().replace('SG_ BadSignal : 24|8@1+ (1,0) [0|32] "" HOST',
                                   'SG_ BadSignal : 24|8@1+ (1,0) [0|16] "" HOST')
    assert text != DBC.read_text()
    p = generate(tmp_path, text)
    assert p.returncode != 0
    assert "TSC_ACK.BadSignal: range ends at 16, but TSC_CONFIG has 17 signals" in p.stderr + p.stdout
