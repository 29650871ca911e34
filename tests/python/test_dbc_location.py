"""Where the tools find the DBC: the package's own tsc.dbc (proto/tsc.dbc itself), TSC_DBC, --dbc."""
import csv
import os
import subprocess
import sys
from importlib.resources import files
from pathlib import Path

import pytest

from tsc_tools import cli, log, proto

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "proto" / "tsc.dbc"
POSE_FIX = {"X_m": 0.5, "Y_m": 0.7, "Theta_rad": 1.0, "ThetaValid": 1, "Weight": 1}


@pytest.fixture(autouse=True)
def default_dbc():
    """Each test starts and ends on the default DBC (--dbc in-process changes the codec's)."""
    proto.use_dbc(None)
    yield
    proto.use_dbc(None)


def renamed(tmp_path, name):
    """proto/tsc.dbc with TSC_POSE_FIX renamed to `name`: a DBC the tools can only know by reading it."""
    path = tmp_path / f"{name}.dbc"
    path.write_text(SOURCE.read_text(encoding="ascii").replace("TSC_POSE_FIX", name), encoding="ascii")
    return path


def pose_fix_log(tmp_path):
    """A candump -L log of one TSC_POSE_FIX to robot 2, encoded on the packaged DBC."""
    fid, data = proto.encode("TSC_POSE_FIX", POSE_FIX, node=2)
    path = tmp_path / "fix.log"
    path.write_text(f"(1700000000.000000) vcan0 {fid:03X}#{data.hex().upper()}\n")
    return path


def messages(csv_path):
    with open(csv_path, newline="") as f:
        return [(row["message"], row["error"]) for row in csv.DictReader(f)]


def run_tool(module, *args, env=None):
    environ = {k: v for k, v in os.environ.items() if k != "TSC_DBC"}
    return subprocess.run(
        [sys.executable, "-m", f"tsc_tools.{module}", *map(str, args)],
        env={**environ, **(env or {})},
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_the_packaged_dbc_is_proto_tsc_dbc():
    packaged = files("tsc_tools") / "tsc.dbc"
    assert proto.PACKAGED_DBC == Path(str(packaged))
    assert proto.PACKAGED_DBC.read_bytes() == SOURCE.read_bytes()
    # A link in git, not a copy: proto/tsc.dbc stays the only file to edit.
    staged = subprocess.run(
        ["git", "ls-files", "-s", "tools/tsc_tools/tsc.dbc"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    assert staged[:1] == ["120000"], staged
    assert os.readlink(ROOT / "tools" / "tsc_tools" / "tsc.dbc") == "../../proto/tsc.dbc"


def test_a_built_package_carries_the_dbc_bytes(tmp_path):
    """setuptools' build_py (what a wheel holds) copies the DBC itself, not the link."""
    pytest.importorskip("setuptools", reason="building the package needs setuptools in the venv")
    lib, meta = tmp_path / "lib", tmp_path / "meta"
    meta.mkdir()
    argv = ["-c", "from setuptools import setup; setup()", "-q", "egg_info", "--egg-base", meta]
    argv += ["build", "--build-base", tmp_path / "build", "build_py", "--build-lib", lib]
    done = subprocess.run([sys.executable, *map(str, argv)], cwd=ROOT / "tools", capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    built = lib / "tsc_tools" / "tsc.dbc"
    assert built.is_file() and not built.is_symlink()
    assert built.read_bytes() == SOURCE.read_bytes()


def test_tsc_dbc_overrides_the_packaged_dbc(tmp_path):
    other = renamed(tmp_path, "TSC_POSE_PIN")
    default = run_tool("send", "--help")
    assert default.returncode == 0 and "pose-fix" in default.stdout and "pose-pin" not in default.stdout
    overridden = run_tool("send", "--help", env={"TSC_DBC": str(other)})
    assert overridden.returncode == 0, overridden.stderr
    assert "pose-pin" in overridden.stdout and "pose-fix" not in overridden.stdout


def test_dbc_option_overrides_the_packaged_dbc(tmp_path):
    frames, out = pose_fix_log(tmp_path), tmp_path / "out.csv"
    assert log.main(["decode", str(frames), "-o", str(out)]) == 0
    assert messages(out) == [("TSC_POSE_FIX", "")]
    other = renamed(tmp_path, "TSC_POSE_PIN")
    for argv in (["decode", "--dbc", other, frames], ["--dbc", other, "decode", frames]):  # after or before it
        assert log.main([*map(str, argv), "-o", str(out)]) == 0
        assert messages(out) == [("TSC_POSE_PIN", "")]
        assert proto.dbc_path() == other
    # --message names are checked against the DBC of --dbc, wherever it stands
    assert log.main(["decode", str(frames), "--message", "TSC_POSE_PIN", "-o", str(out), "--dbc", str(other)]) == 0
    assert messages(out) == [("TSC_POSE_PIN", "")]


def test_dbc_option_overrides_tsc_dbc(tmp_path):
    frames, out = pose_fix_log(tmp_path), tmp_path / "out.csv"
    env = {"TSC_DBC": str(renamed(tmp_path, "TSC_POSE_PAD"))}
    assert run_tool("log", "decode", frames, "-o", out, env=env).returncode == 0
    assert messages(out) == [("TSC_POSE_PAD", "")]
    done = run_tool("log", "decode", frames, "-o", out, "--dbc", renamed(tmp_path, "TSC_POSE_PIN"), env=env)
    assert done.returncode == 0, done.stderr
    assert messages(out) == [("TSC_POSE_PIN", "")]


def test_a_dbc_that_cannot_be_read_ends_the_tool_naming_it(tmp_path, capsys):
    bad = tmp_path / "bad.dbc"
    bad.write_text("garbage\n")
    for path, why in ((tmp_path / "missing.dbc", "No such file or directory"), (bad, "Invalid syntax at line 1")):
        with pytest.raises(SystemExit) as ended:
            cli.use_dbc_arg(["decode", "--dbc", str(path), "x.log"])
        assert ended.value.code == 2
        err = capsys.readouterr().err
        assert f"--dbc {path}: cannot read the DBC: " in err and why in err, err
        assert proto.dbc_path() == proto.DBC_PATH  # the codec keeps the DBC it had
    done = run_tool("monitor", "--once", env={"TSC_DBC": str(tmp_path / "missing.dbc")})
    assert done.returncode == 2
    assert f"{tmp_path / 'missing.dbc'} (TSC_DBC, else the packaged DBC): cannot read the DBC" in done.stderr
