"""proto/gen_codec.py: what it emits for the DBC, and the DBCs it refuses because the binary32
codec could not carry them exactly."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "proto" / "tsc.dbc"
GEN = ROOT / "proto" / "gen_codec.py"


def generate(tmp_path: Path, text: str) -> subprocess.CompletedProcess:
    dbc = tmp_path / "t.dbc"
    dbc.write_text(text)
    return subprocess.run([sys.executable, str(GEN), str(dbc), str(tmp_path / "gen")], capture_output=True, text=True)


def test_the_dbc_generates_with_diag_frames_per_period(tmp_path):
    p = generate(tmp_path, DBC.read_text())
    assert p.returncode == 0, p.stderr
    header = (tmp_path / "gen" / "tsc_proto.h").read_text()
    assert "#define TSC_DIAG_FRAMES_PER_PERIOD 3u" in header
    assert "#define TSC_POSE_FRAMES_PER_PERIOD 1u" in header
    source = (tmp_path / "gen" / "tsc_proto.c").read_text()
    assert 'TSC_CODEC_NAME("UniqueId5")' in source  # names can be left out of an image


def test_a_signal_beyond_2_19_raw_steps_is_refused(tmp_path):
    # a 24-bit unique-id part: binary32 cannot tell 16777215.3 from 16777215
    text = DBC.read_text().replace('SG_ UniqueId2 m3 : 40|16@1+ (1,0) [0|65535] "" HOST',
                                   'SG_ UniqueId2 m3 : 40|24@1+ (1,0) [0|16777215] "" HOST')
    assert text != DBC.read_text()
    p = generate(tmp_path, text)
    assert p.returncode != 0
    assert "TSC_DIAG.UniqueId2: raw range beyond +-2^19" in p.stderr + p.stdout


def test_a_bad_signal_range_short_of_the_largest_command_is_refused(tmp_path):
    # TSC_CONFIG has 17 signals: a nack of its last one must be encodable
    text = DBC.read_text().replace('SG_ BadSignal : 24|8@1+ (1,0) [0|32] "" HOST',
                                   'SG_ BadSignal : 24|8@1+ (1,0) [0|16] "" HOST')
    assert text != DBC.read_text()
    p = generate(tmp_path, text)
    assert p.returncode != 0
    assert "TSC_ACK.BadSignal: range ends at 16, but TSC_CONFIG has 17 signals" in p.stderr + p.stdout
