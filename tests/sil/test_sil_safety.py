"""Peer avoidance between SIL robots on a real vcan bus, with no dispatcher to plan around it.

Runs inside tools/vcan-run (see `make test-sil`). A scripted host (silhost.Host: the
heartbeat, then one final waypoint per robot) sends pairs of robots straight at each other;
only their own safety filters, fed by each other's TSC_POSE frames, keep them apart. Each
scenario asserts the separation (no two centres closer than r_i + r_j + 0.025 m, half the
default margin, from the poses the robots broadcast, interpolated on one clock), that every
robot reaches its target and holds there, and the time taken against driving alone.

The scenario machinery is tests/sil/safetykit.py.
"""
import math

from safetykit import ALONE_S, Robot, check, closest_approach, run_scenario

HEAD_ON = [Robot(1, (0.0, 0.0, 0.0), (3.0, 0.0)), Robot(2, (3.0, 0.0, math.pi), (0.0, 0.0))]
CROSSING = [Robot(3, (18.5, 0.0, 0.0), (21.5, 0.0)), Robot(4, (20.0, -1.5, math.pi / 2), (20.0, 1.5))]


def test_head_on_and_crossing_pairs_keep_apart_and_arrive():
    robots = HEAD_ON + CROSSING
    result = run_scenario("pairs", robots)
    check(result, robots, ALONE_S, 1.6)
    for scene in (HEAD_ON, CROSSING):  # each scene came close (the filter had work to do)
        d, pair, _ = closest_approach({r.node: result.tracks[r.node] for r in scene}, 0.005)
        assert d < 0.8, f"robots {pair} never came near each other ({d:.3f} m): the scene tests nothing"
