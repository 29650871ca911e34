"""A fifth of the robots' TSC_POSE frames lost between them: they still keep apart and arrive.

Two SIL robots meet head-on, one on each bus (robot 1 with the scripted host on vcan0, robot 2
on vcan1), so every pose one hears of the other crossed tsc-can-bridge, which drops 20 % of
the TSC_POSE frames (--only TSC_POSE: commands, statuses and heartbeats cross unharmed). No
dispatcher: only the robots' safety filters, on what is left of each other's poses, keep them
apart (test_sil_safety's scenario, assertions and measurement: the poses as each robot sent
them, on its own bus).
"""
import math
import os

import faultlib as fl

os.environ.setdefault("TSC_SIL_OUT", str(fl.OUT))
import test_sil_safety as ss  # noqa: E402  (after TSC_SIL_OUT: it names the output folder)

LOSS = 0.2


def test_head_on_pair_with_a_fifth_of_the_poses_lost():
    robots = [ss.Robot(1, (0.0, 0.0, 0.0), (3.0, 0.0), bus=fl.HOST_BUS),
              ss.Robot(2, (3.0, 0.0, math.pi), (0.0, 0.0), bus=fl.ROBOT_BUS)]
    bridge = fl.Bridge("pose-loss", ["--seed", "3", "--loss", str(LOSS), "--only", "TSC_POSE"])
    try:
        result = ss.run_scenario("pose-loss", robots, host_bus=fl.HOST_BUS)
    finally:
        summary = bridge.stop()
    ss.check(result, robots, ss.ALONE_S, 1.6)
    for direction in ("to_robot", "to_host"):  # robot 1's poses to robot 2, and back
        d = summary[direction]
        assert d["received"] > 50, (direction, d)
        assert abs(d["lost"] / d["received"] - LOSS) < 0.08, (direction, d)
        assert d["unfaulted"] > 0, (direction, d)  # heartbeats, statuses, the waypoint
    print(f"test_fault_peers: poses lost {summary['to_robot']['lost']} of {summary['to_robot']['received']} "
          f"(1 -> 2) and {summary['to_host']['lost']} of {summary['to_host']['received']} (2 -> 1)")
