"""tsc-plot: PNGs of the asked pixel size from a fixture run folder, its summary.json, a bus log;
footprints and the closest approach on the fixture and on a real tsc-sim run."""
import json
import math
import struct
import subprocess

import can
import pytest

import runfixture as fixture
from tsc_tools import log, plot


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


# ---- footprints and the closest approach ------------------------------------------------------

def _patch(fig, gid):
    found = [p for ax in fig.axes for p in ax.patches if p.get_gid() == gid]
    assert len(found) == 1, f"{len(found)} patches with gid {gid!r}"
    return found[0]


def _artist(fig, gid):
    found = [a for ax in fig.axes for a in ax.get_children() if a.get_gid() == gid]
    assert len(found) == 1, f"{len(found)} artists with gid {gid!r}"
    return found[0]


def _draw(fig, path):
    """Render for real (Agg) and write the PNG."""
    fig.canvas.draw()
    fig.savefig(path, format="png", dpi=fig.dpi)
    return png_size(path)


def test_footprints_and_closest_approach_from_the_paths(run_dir, tmp_path):
    """The fixture's summary has no radii and no closest approach: radii come from TSC_STATUS
    in its bus log, the closest approach from trajectories.csv (recomputed here by brute force
    over the rows, both robots being sampled at the same times)."""
    run = plot.load(run_dir)
    fig = plot.figure(run, (1200, 480))
    s = json.loads((run_dir / "summary.json").read_text())
    for r in s["robots"]:
        final = _patch(fig, f"footprint-final-{r['id']}")
        assert final.radius == pytest.approx(0.18)  # TSC_STATUS Radius_m of the fixture's frames
        assert final.center == pytest.approx(tuple(r["final"][:2]))
        start = _patch(fig, f"footprint-start-{r['id']}")
        assert start.center == pytest.approx(tuple(r["start"][:2])) and start.get_linestyle() == "--"
        assert start.get_alpha() < final.get_alpha() or not start.get_fill()
    rows = {}
    for line in (run_dir / "trajectories.csv").read_text().splitlines()[1:]:
        t, rid, x, y = line.split(",")[:4]
        rows.setdefault(t, {})[int(rid)] = (float(x), float(y))
    best = min((math.dist(p[1], p[2]), float(t), p[1], p[2]) for t, p in rows.items() if len(p) == 2)
    a, b = _patch(fig, "closest-1"), _patch(fig, "closest-2")
    assert a.center == pytest.approx(best[2], abs=1e-9) and b.center == pytest.approx(best[3], abs=1e-9)
    assert math.dist(a.center, b.center) == pytest.approx(best[0], abs=1e-9)
    line = _artist(fig, "closest-line")
    assert list(line.get_xdata()) == pytest.approx([best[2][0], best[3][0]])
    label = _artist(fig, "closest-label").get_text()
    assert label == f"closest {best[0]:.3f} m\nrobots 1 and 2, t = {best[1]:.1f} s"
    assert "closest approach (paths)" in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert _draw(fig, tmp_path / "fp.png") == (1200, 480)


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory, root, build_dir):
    """A real tsc-sim run of the demo's Fig. 4 scenario, every robot with its own footprint."""
    sim = build_dir / "host" / "tsc-sim"
    assert sim.exists(), f"{sim} is missing: run 'make all' first"
    d = tmp_path_factory.mktemp("sim")
    robots = (root / "tests/demo/scenarios/fig4-robots.csv").read_text().splitlines()
    radii = ["0.15", "0.177", "0.2", "0.12"]
    (d / "robots.csv").write_text("\n".join([robots[0] + ",radius_m"] + [f"{r},{q}" for r, q in zip(robots[1:], radii)])
                                  + "\n")
    out = d / "run"
    subprocess.run([str(sim), "--clients", str(root / "tests/demo/scenarios/fig4-clients.csv"), "--robots",
                    str(d / "robots.csv"), "--profile", "unicycle", "--out", str(out), "--quiet"], check=True)
    return out


def test_sim_run_draws_each_footprint_and_the_reported_closest_approach(sim_run):
    """Radii and closest approach as summary.json reports them, the pair placed from truth.csv."""
    s = json.loads((sim_run / "summary.json").read_text())
    fig = plot.figure(plot.load(sim_run))
    by_id = {r["id"]: r for r in s["robots"]}
    assert sorted(round(r["radius_m"], 3) for r in by_id.values()) == [0.12, 0.15, 0.18, 0.2]  # as TSC_STATUS carries them
    for rid, r in by_id.items():
        final = _patch(fig, f"footprint-final-{rid}")
        assert final.radius == r["radius_m"]
        assert final.center == pytest.approx(tuple(r["final"][:2]))
    c = s["min_separation"]
    assert c["source"] == "ground truth" and c["t"] > 0  # mid-run, not at the start
    a, b = c["pair"]
    pa, pb = _patch(fig, f"closest-{a}"), _patch(fig, f"closest-{b}")
    assert (pa.radius, pb.radius) == (by_id[a]["radius_m"], by_id[b]["radius_m"])
    # placed from truth.csv (sampled every 0.1 s) at the reported time: the distance agrees
    assert math.dist(pa.center, pb.center) == pytest.approx(s["min_separation_m"], abs=0.002)
    label = _artist(fig, "closest-label").get_text()
    assert label == f"closest {s['min_separation_m']:.3f} m\nrobots {a} and {b}, t = {c['t']:.1f} s"
    assert "closest approach (ground truth)" in [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert _draw(fig, sim_run / "plot.png") == (1500, 500)


def test_bad_truth_file_is_named(sim_run, tmp_path, capsys):
    bad = tmp_path / "run"
    bad.mkdir()
    for name in ("summary.json", "trajectories.csv"):
        (bad / name).write_text((sim_run / name).read_text())
    (bad / "truth.csv").write_text("t,id,x,y,theta,state\n0.0,1,1.0,2.0,0.78,0\n0.1,1,oops,2.0,0.78,0\n")
    with pytest.raises(SystemExit) as exc:
        plot.main([str(bad), "-o", str(tmp_path / "x.png")])
    assert exc.value.code == 2
    assert f"{bad / 'truth.csv'}:3: field 'x': not a number: 'oops'" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
