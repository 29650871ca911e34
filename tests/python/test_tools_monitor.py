"""tsc-monitor: fleet state from a scripted frame sequence on python-can's virtual bus."""
import threading
import uuid

import can
import pytest

from tsc_tools import monitor, names, proto
from tsc_tools.fleet import Fleet, RateMeter

T0 = 1000.0
Q_INDEX = [s.name for s in proto.message("TSC_CONFIG").signals].index("Q") + 1  # BadSignal is 1-based


def frame(t, name, values, node=0):
    fid, data = proto.encode(name, values, node)
    return can.Message(timestamp=t, arbitration_id=fid, data=data, is_extended_id=False)


def status(t, node, seq, alpha, state=2, saturated=0, base_fault=0, final=0):
    return frame(t, "TSC_STATUS", {"State": state, "Saturated": saturated, "Detour": 0, "BaseFault": base_fault,
                                   "CanErrorPassive": 0, "Seq": seq, "Final": final, "QueueDepth": 2,
                                   "Avoiding": 0, "Blocked": 0, "Alpha_rad": alpha, "Rho_m": 1.25,
                                   "Radius_m": 0.18}, node)


def script():
    """Two robots, host commands and answers, plus an unknown id and three malformed frames."""
    frames = [frame(T0, "TSC_HOST_HEARTBEAT", {"PlanEpoch": 3, "Counter": 0, "HostState": 2, "GoneNode": 0, "Insecure": 0})]
    for seq, (x, y) in enumerate([(1.5, 2.0), (2.5, -1.0)]):
        frames.append(frame(T0 + 0.01, "TSC_WAYPOINT", {"PlanEpoch": 3, "Seq": seq, "Final": seq, "X_m": x, "Y_m": y}, 1))
        frames.append(frame(T0 + 0.02, "TSC_WAYPOINT_ACK", {"PlanEpoch": 3, "Seq": seq, "Result": 0,
                                                             "QueueDepth": seq + 1, "BadSignal": 0}, 1))
    frames.append(frame(T0 + 0.03, "TSC_ROBOT_HEARTBEAT", {"State": 2, "Profile": 0, "FwMajor": 1, "FwMinor": 0,
                                                           "Speed_m_s": 0.2, "PlanEpoch": 3, "Counter": 0, "Insecure": 0}, 1))
    for i in range(10):  # robot 1 pose at exactly 10 Hz
        frames.append(frame(T0 + 0.1 * (i + 1), "TSC_POSE", {"X_m": 0.1 * i, "Y_m": -0.25, "Theta_rad": 0.5,
                                                             "Counter": i}, 1))
    frames.append(status(T0 + 0.5, 1, 1, -0.1234, saturated=1))
    frames.append(frame(T0 + 0.55, "TSC_DIAG", {"DiagPage": 0, "CanTxErrors": 3, "CanRxErrors": 0, "CanState": 1,
                                                "BusOffCount": 0, "FramesRefused": 2, "CanRxOverruns": 7}, 1))
    frames.append(frame(T0 + 0.56, "TSC_DIAG", {"DiagPage": 2, "BaseInfo": 1, "HwMajor": 1, "HwMinor": 0, "HwPatch": 4,
                                                "FwMajor": 1, "FwMinor": 2, "FwPatch": 0}, 1))
    frames.append(frame(T0 + 0.6, "TSC_CONFIG", {"Page": 1, "P": 0.7, "Q": 2.0, "K_1_s": 1.0}, 2))
    frames.append(frame(T0 + 0.61, "TSC_ACK", {"Function": proto.message("TSC_CONFIG").frame_id >> 7, "Page": 1,
                                               "Result": names.choice_value(proto.message("TSC_ACK").get_signal_by_name("Result"), "Q_OUT_OF_RANGE"),
                                               "BadSignal": Q_INDEX, "Counter": 0}, 2))
    frames.append(status(T0 + 0.7, 2, 0, 0.5, state=4, base_fault=1))
    frames.append(frame(T0 + 0.8, "TSC_ESTOP", {"Command": 1, "TargetNode": 0}))
    bad = [
        can.Message(timestamp=T0 + 0.9, arbitration_id=0x7AA, data=b"\x01\x02", is_extended_id=False),
        can.Message(timestamp=T0 + 0.91, arbitration_id=0x12345, data=b"\xAA", is_extended_id=True),
        can.Message(timestamp=T0 + 0.92, arbitration_id=0x381, data=b"\x01\x02", is_extended_id=False),  # DLC
        # Alpha_rad raw 0x7FFF = 3.2767 rad, outside [-3.1416, 3.1416]
        can.Message(timestamp=T0 + 0.93, arbitration_id=0x382, data=bytes([2, 0, 0, 0xFF, 0x7F, 0, 0, 18]),
                    is_extended_id=False),
        can.Message(timestamp=T0 + 0.94, arbitration_id=0x282, data=bytes([9, 0, 0, 0, 0, 0, 0, 0]),
                    is_extended_id=False),  # Page 9: no such page
    ]
    return frames + bad


def fed(frames):
    fleet = Fleet()
    for msg in frames:
        fleet.update(msg)
    return fleet


def test_rate_meter_is_exact_on_a_periodic_stream_and_decays():
    meter = RateMeter(window_s=5.0)
    for i in range(11):
        meter.add(10.0 + 0.1 * i)
    assert meter.rate(11.0) == pytest.approx(10.0)
    assert meter.rate(13.0) == pytest.approx(10 / 3.0)
    assert meter.rate(16.5) == 0.0


def test_fleet_state_from_the_script():
    fleet = fed(script())
    assert sorted(fleet.robots) == [1, 2]
    r1, r2 = fleet.robots[1], fleet.robots[2]
    assert r1.state_name == "TRACKING" and r2.state_name == "ESTOP"
    assert r1.pose["X_m"] == pytest.approx(0.9) and r1.pose["Theta_rad"] == pytest.approx(0.5)
    epoch, seq, wp = r1.current_waypoint()
    assert (epoch, seq, wp["X_m"], wp["Y_m"]) == (3, 1, 2.5, -1.0)
    assert r1.status["Alpha_rad"] == pytest.approx(-0.1234)
    assert r1.flags() == ["sat"] and r2.flags() == ["base"]
    assert r1.answer == "wp 3/1 OK"
    assert r2.command == "config GAINS"
    assert r2.answer == "config GAINS Q_OUT_OF_RANGE bad Q"
    assert r1.rates["TSC_POSE"].rate(T0 + 1.0) == pytest.approx(10.0)
    assert fleet.host.heartbeat["PlanEpoch"] == 3 and fleet.host.estop == "STOP -> all"
    assert set(fleet.unknown) == {(0x7AA, False), (0x12345, True)}
    assert set(fleet.refused) == {0x381, 0x382, 0x282}
    assert fleet.refused[0x381].error == "TSC_STATUS: DLC: 2 bytes, expected 8"
    assert "Alpha_rad: RANGE" in fleet.refused[0x382].error
    assert "TSC_CONFIG.Page: RANGE" in fleet.refused[0x282].error
    assert (r1.refused, r2.refused) == (1, 2)
    assert fleet.frames == len(script())


def test_table_shows_robots_unknown_and_refused_frames():
    text = monitor.render(fed(script()), now=T0 + 1.0)
    lines = text.splitlines()
    row1 = next(line for line in lines if line.startswith("   1 ") or line.startswith("1 "))
    for cell in ("TRACKING", "0.200", "ERROR_WARNING tx3 rx0 refused2 lost7 base fw1.2.0", "0.900", "-0.250", "3/1 (2.500, -1.000) ", "-0.1234", "1.250", "sat", "wp 3/1 OK"):
        assert cell in row1, (cell, row1)
    assert "host: DEPLOYING epoch 3" in text and "estop: STOP -> all" in text
    assert "0x7AA" in text and "01 02" in text and "0x00012345" in text
    assert "TSC_STATUS: DLC: 2 bytes, expected 8" in text
    rates = lines[lines.index("frames/s") + 1:]
    assert "pose" in rates[0] and "10.0" in rates[1]


def test_watch_on_a_virtual_bus_never_crashes_on_bad_frames():
    channel = f"mon-{uuid.uuid4().hex}-bus"
    with can.Bus(interface="virtual", channel=channel, ignore_config=True) as rx, \
            can.Bus(interface="virtual", channel=channel, ignore_config=True, preserve_timestamps=True) as tx:
        for msg in script():
            tx.send(msg)
        stop = threading.Event()
        draws = []

        def draw(fleet, now):
            draws.append(fleet.frames)
            if fleet.frames == len(script()):
                stop.set()

        fleet, now = monitor.watch(rx, duration_s=5.0, stop=stop, refresh_s=0.01, draw=draw)
    assert fleet.frames == len(script()) and draws
    assert fleet.robots[1].current_waypoint()[:2] == (3, 1)
    assert "refused frames" in monitor.render(fleet, now)


def test_cli_on_a_virtual_bus_prints_the_final_table(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    channel = f"mon-{uuid.uuid4().hex}-bus"

    def feed():
        with can.Bus(interface="virtual", channel=channel, ignore_config=True) as tx:
            for msg in script():
                tx.send(msg)
    timer = threading.Timer(0.1, feed)
    timer.start()
    assert monitor.main(["-i", "virtual", "-c", channel, "--duration", "0.6", "--once"]) == 0
    timer.join()
    out = capsys.readouterr().out
    assert out.startswith(f"tsc-monitor") and f"frames {len(script())} " in out
    assert "TRACKING" in out and "STOP -> all" in out and "Alpha_rad: RANGE" in out


def test_cli_reads_a_log_file(tmp_path, capsys):
    path = tmp_path / "s.log"
    with can.CanutilsLogWriter(str(path)) as writer:
        for msg in script():
            writer.on_message_received(msg)
    assert monitor.main(["--file", str(path)]) == 0
    out = capsys.readouterr().out
    assert "TRACKING" in out and "Q_OUT_OF_RANGE" in out and "0x7AA" in out
