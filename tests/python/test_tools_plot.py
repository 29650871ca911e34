"""tsc-plot: PNGs of the asked pixel size from a fixture run folder, its summary.json, a bus log."""
import json
import struct

import can
import pytest

from tsc_tools import fixture, log, plot


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return fixture.write_run(tmp_path_factory.mktemp("run"))


def test_fixture_follows_the_dispatcher_schema(run_dir):
    s = json.loads((run_dir / "summary.json").read_text())
    assert set(s) == {"scenario", "mode", "method", "speedup", "clients", "assignment", "robots", "H",
                      "deployment_time_s", "events"}
    assert s["mode"] in ("direct", "paper") and len(s["assignment"]) == len(s["clients"]) == 50
    ids = {r["id"] for r in s["robots"]}
    assert set(s["assignment"]) <= ids
    for r in s["robots"]:
        assert set(r) == {"id", "speed", "start", "final", "clients", "waypoints"}
        assert r["clients"] == s["assignment"].count(r["id"])
        assert {tuple(sorted(w)) for w in r["waypoints"]} == {("epoch", "final", "seq", "t", "x", "y")}
    assert all(len(h) == 3 for h in s["H"]) and s["H"][-1][1] < s["H"][0][1]  # H falls as robots deploy
    assert {e["type"] for e in s["events"]} == {"plan", "arrived"}
    assert (run_dir / "trajectories.csv").read_text().splitlines()[0] == "t,id,x,y,theta,state"
    first = next(log.read(run_dir / "bus.log"))
    assert log.decode_frame(first)[3] == ""


def test_run_folder_has_every_panel(run_dir):
    run = plot.load(run_dir)
    assert sorted(run.tracks) == [1, 2] and run.H and run.clients
    for track in run.tracks.values():
        assert track.path and track.alpha and track.waypoints and track.start and track.final
    out = plot.plot(run, run_dir / "a.png")
    assert png_size(out) == (1500, 500)


def test_summary_json_with_a_custom_size(run_dir, tmp_path):
    out = tmp_path / "b.png"
    assert plot.main([str(run_dir / "summary.json"), "-o", str(out), "--size", "900x420", "--dpi", "90"]) == 0
    assert png_size(out) == (900, 420)


def test_summary_json_alone(run_dir, tmp_path):
    """Only summary.json: no paths, no alpha; start, final and waypoints still drawn."""
    (tmp_path / "summary.json").write_text((run_dir / "summary.json").read_text())
    run = plot.load(tmp_path / "summary.json")
    assert all(not t.path and not t.alpha and t.final for t in run.tracks.values())
    assert png_size(plot.plot(run, tmp_path / "c.png", (800, 400))) == (800, 400)


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf"])
def test_bus_log_alone(run_dir, tmp_path, suffix):
    path = tmp_path / f"bus{suffix}"
    with can.Logger(str(path)) as writer:
        for msg in log.read(run_dir / "bus.log"):
            writer.on_message_received(msg)
    run = plot.load(path)
    assert not run.clients and not run.H and sorted(run.tracks) == [1, 2]
    assert all(t.path and t.alpha and t.waypoints for t in run.tracks.values())
    if suffix == ".log":  # drawing is the same whatever the format: draw once
        assert plot.main([str(path)]) == 0
        assert png_size(path.with_suffix(".png")) == (1500, 500)


def test_bus_log_with_bad_frames_still_plots(run_dir, tmp_path, capsys):
    path = tmp_path / "mixed.log"
    path.write_text((run_dir / "bus.log").read_text() + "(1700000100.0) vcan0 401#01\n(1700000100.1) vcan0 7AA#00\n")
    assert plot.main([str(path), "-o", str(tmp_path / "m.png")]) == 0
    assert "2 frames not decoded" in capsys.readouterr().err
    assert png_size(tmp_path / "m.png") == (1500, 500)


def test_bad_size_is_refused(run_dir):
    with pytest.raises(SystemExit):
        plot.main([str(run_dir), "--size", "big"])
