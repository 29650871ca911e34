"""tsc-send: refuses bad values before touching the bus, sends the right frames, reads answers."""
import threading
import uuid

import can
import pytest

from tsc_tools import cli, names, proto, send


def result(name, message="TSC_ACK"):
    return names.choice_value(proto.message(message).get_signal_by_name("Result"), name)


def channel():
    return f"send-{uuid.uuid4().hex}-bus"


def bus(name, **kw):
    return can.Bus(interface="virtual", channel=name, ignore_config=True, **kw)


@pytest.fixture
def clean_env(tmp_path, monkeypatch):
    """No python-can config from the developer's home or environment leaks into CLI runs."""
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path)
    for var in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_BITRATE", "CAN_CONFIG"):
        monkeypatch.delenv(var, raising=False)


@pytest.fixture
def no_bus(monkeypatch):
    """Fail the test if the tool opens a bus at all."""
    def refuse(ns, **kw):
        raise AssertionError("the bus was opened")
    monkeypatch.setattr(cli, "open_bus", refuse)


def decoded(msg):
    return proto.decode(msg.arbitration_id, msg.data)


def run(name, argv):
    """main(argv) on virtual channel `name`; returns (exit status, frames seen on the bus)."""
    with bus(name) as rx:
        rc = send.main(argv[:1] + ["-i", "virtual", "-c", name] + argv[1:])
        frames = []
        while (msg := rx.recv(0.05)) is not None:
            frames.append(msg)
    return rc, frames


WAYPOINT = ["waypoint", "--node", "3", "--plan-epoch", "7", "--seq", "2", "--final", "--x-m", "1.5", "--y-m", "-2.25"]


@pytest.mark.parametrize("argv, why", [
    (["waypoint", "--node", "3", "--plan-epoch", "7", "--seq", "2", "--x-m", "600", "--y-m", "0"],
     "TSC_WAYPOINT.X_m: RANGE"),
    (["waypoint", "--node", "3", "--plan-epoch", "7", "--seq", "2", "--x-m", "nan", "--y-m", "0"],
     "TSC_WAYPOINT.X_m: NAN"),
    (["waypoint", "--node", "3", "--plan-epoch", "7", "--seq", "200", "--x-m", "0", "--y-m", "0"],
     "TSC_WAYPOINT.Seq: RANGE"),
    (["waypoint", "--node", "3", "--plan-epoch", "7", "--seq", "1.5", "--x-m", "0", "--y-m", "0"],
     "TSC_WAYPOINT.Seq: ARG: not an integer"),
    (["waypoint", "--node", "0", "--plan-epoch", "7", "--seq", "1", "--x-m", "0", "--y-m", "0"],
     "TSC_WAYPOINT: ARG: node 0"),
    (["waypoint", "--node", "128", "--plan-epoch", "7", "--seq", "1", "--x-m", "0", "--y-m", "0"],
     "TSC_WAYPOINT: ARG: node id 128"),
    (["estop", "--node", "200"], "TSC_ESTOP.TargetNode: RANGE"),
    (["config", "--node", "1", "motion", "--speed-m-s", "3", "--profile", "KOBUKI", "--omega-max-rad-s", "0",
      "--loop-rate-hz", "100"], "TSC_CONFIG.Speed_m_s: RANGE"),
    (["config", "gains", "--node", "1", "--p", "0.4", "--q", "2", "--k-1-s", "1"], "TSC_CONFIG.P: RANGE"),
    (["config", "motion", "--node", "1", "--speed-m-s", "0.5", "--profile", "FAST", "--omega-max-rad-s", "0",
      "--loop-rate-hz", "100"], "TSC_CONFIG.Profile: ARG: not a number or a value name"),
    (["pose-fix", "--node", "2", "--x-m", "0", "--y-m", "0", "--theta-rad", "4", "--weight", "1"],
     "TSC_POSE_FIX.Theta_rad: RANGE"),
    (["pose-fix", "--node", "2", "--x-m", "0", "--y-m", "0", "--theta-rad", "0", "--weight", "0"],
     "TSC_POSE_FIX.Weight: RANGE"),
])
def test_bad_values_are_refused_before_the_bus_is_opened(argv, why, no_bus, capsys):
    assert send.main(argv) == send.EXIT_USAGE
    err = capsys.readouterr().err
    assert "refused, nothing sent" in err and why in err, err


def test_missing_option_is_a_usage_error(no_bus):
    with pytest.raises(SystemExit) as exc:
        send.main(["config", "tracking", "--node", "1", "--eta", "0.5"])
    assert exc.value.code == 2


def test_waypoint_frame(clean_env, capsys):
    rc, frames = run(channel(), WAYPOINT)
    assert rc == 0 and len(frames) == 1
    assert decoded(frames[0]) == ("TSC_WAYPOINT", 3, {"PlanEpoch": 7, "Seq": 2, "Final": 1, "X_m": 1.5, "Y_m": -2.25})
    fid, data = proto.encode("TSC_WAYPOINT", {"PlanEpoch": 7, "Seq": 2, "Final": 1, "X_m": 1.5, "Y_m": -2.25}, 3)
    assert f"{fid:03X}#{data.hex().upper()}" in capsys.readouterr().out


@pytest.mark.parametrize("argv, name, node, values", [
    (["estop"], "TSC_ESTOP", 0, {"Command": 1, "TargetNode": 0}),
    (["estop", "--node", "4"], "TSC_ESTOP", 0, {"Command": 1, "TargetNode": 4}),
    (["clear", "--node", "0"], "TSC_ESTOP", 0, {"Command": 2, "TargetNode": 0}),
    (["config", "--node", "0", "motion", "--speed-m-s", "0.5", "--profile", "unicycle", "--omega-max-rad-s", "2.5",
      "--loop-rate-hz", "100"], "TSC_CONFIG", 0,
     {"Page": 0, "Speed_m_s": 0.5, "Profile": 1, "OmegaMax_rad_s": 2.5, "LoopRate_Hz": 100}),
    (["config", "tracking", "--node", "5", "--eta", "0.25", "--arrival-radius-m", "0.05",
      "--heartbeat-timeout-ms", "500"], "TSC_CONFIG", 5,
     {"Page": 2, "Eta": 0.25, "ArrivalRadius_m": 0.05, "HeartbeatTimeout_ms": 500}),
    (["config", "telemetry", "--node", "1", "--pose-period-ms", "100", "--status-period-ms", "200",
      "--heartbeat-period-ms", "500"], "TSC_CONFIG", 1,
     {"Page": 3, "PosePeriod_ms": 100, "StatusPeriod_ms": 200, "HeartbeatPeriod_ms": 500}),
    (["pose-fix", "--node", "2", "--x-m", "0.5", "--y-m", "-0.75", "--theta-rad", "1.5708", "--theta-valid",
      "--weight", "0.5"], "TSC_POSE_FIX", 2,
     {"X_m": 0.5, "Y_m": -0.75, "Theta_rad": 1.5708, "ThetaValid": 1, "Weight": 0.5}),
])
def test_command_frames(clean_env, argv, name, node, values):
    rc, frames = run(channel(), argv)
    assert rc == 0 and len(frames) == 1
    got_name, got_node, got = decoded(frames[0])
    assert (got_name, got_node) == (name, node)
    assert got == pytest.approx(values)


def responder(name, answer, ready):
    """A stand-in robot 3: answers the first command frame with `answer(values)` frames."""
    def serve():
        with bus(name) as robot:
            ready.set()
            msg = robot.recv(2.0)
            if msg is None:
                return
            cmd, _, values = decoded(msg)
            for out_name, out_values, node in answer(cmd, values):
                fid, data = proto.encode(out_name, out_values, node)
                robot.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
    thread = threading.Thread(target=serve)
    thread.start()
    ready.wait(2.0)
    return thread


def wp_ack(result, bad_signal=0, seq_offset=0):
    def answer(cmd, v):
        other = {"PlanEpoch": v["PlanEpoch"], "Seq": v["Seq"] + 1, "Result": 0, "QueueDepth": 0, "BadSignal": 0}
        mine = {"PlanEpoch": v["PlanEpoch"], "Seq": v["Seq"] + seq_offset, "Result": result,
                "QueueDepth": 1, "BadSignal": bad_signal}
        return [("TSC_WAYPOINT_ACK", other, 3), ("TSC_WAYPOINT_ACK", mine, 3)]  # the unrelated ack comes first
    return answer


def test_wait_ack_prints_the_matching_waypoint_ack(clean_env, capsys):
    name = channel()
    thread = responder(name, wp_ack(0), threading.Event())
    rc, _ = run(name, WAYPOINT + ["--wait-ack", "2"])
    thread.join()
    out = capsys.readouterr().out
    assert rc == send.EXIT_OK
    assert "node 3: TSC_WAYPOINT_ACK OK PlanEpoch=7 Seq=2 QueueDepth=1 BadSignal=0" in out


def test_wait_ack_reports_a_refusal(clean_env, capsys):
    name = channel()
    thread = responder(name, wp_ack(result("QUEUE_FULL", "TSC_WAYPOINT_ACK")), threading.Event())
    rc, _ = run(name, WAYPOINT + ["--wait-ack", "2"])
    thread.join()
    assert rc == send.EXIT_REFUSED and "TSC_WAYPOINT_ACK QUEUE_FULL" in capsys.readouterr().out


def test_wait_ack_on_config_uses_tsc_ack_with_function_and_page(clean_env, capsys):
    name = channel()
    function = proto.message("TSC_CONFIG").frame_id >> proto.NODE_BITS
    k_index = [s.name for s in proto.message("TSC_CONFIG").signals].index("K_1_s") + 1

    def answer(cmd, v):
        return [("TSC_ACK", {"Function": function, "Page": 2, "Result": 0, "BadSignal": 0, "Counter": 0}, 3),  # other page
                ("TSC_ACK", {"Function": function, "Page": 1, "Result": result("K_OUT_OF_RANGE"), "BadSignal": k_index, "Counter": 0}, 3)]
    thread = responder(name, answer, threading.Event())
    rc, _ = run(name, ["config", "gains", "--node", "3", "--p", "0.7", "--q", "2", "--k-1-s", "1", "--wait-ack", "2"])
    thread.join()
    out = capsys.readouterr().out
    assert rc == send.EXIT_REFUSED and "TSC_ACK K_OUT_OF_RANGE" in out and "Page=1" in out
    assert out.rstrip().endswith(f"BadSignal={k_index} Counter=0 (K_1_s)")


def test_wait_ack_times_out(clean_env, capsys):
    rc, _ = run(channel(), WAYPOINT + ["--wait-ack", "0.2"])
    assert rc == send.EXIT_NO_ANSWER and "no answer within 0.2 s" in capsys.readouterr().err


def test_pose_fix_silence_is_success(clean_env, capsys):
    rc, _ = run(channel(), ["pose-fix", "--node", "2", "--x-m", "0", "--y-m", "0", "--theta-rad", "0",
                            "--weight", "1", "--wait-ack", "0.1"])
    assert rc == send.EXIT_OK and "answered only when refused" in capsys.readouterr().out


def test_api_for_tests_build_send_and_answers():
    name = channel()
    cmd = send.build("TSC_ESTOP", {"Command": 1}, 0)
    assert cmd.values["TargetNode"] == 0 and cmd.frame_id == proto.message("TSC_ESTOP").frame_id
    function = cmd.frame_id >> proto.NODE_BITS
    with bus(name) as host, bus(name) as robots:
        for node in (1, 2):
            fid, data = proto.encode("TSC_ACK", {"Function": function, "Page": 0, "Result": 0, "BadSignal": 0, "Counter": 0}, node)
            robots.send(can.Message(arbitration_id=fid, data=data, is_extended_id=False))
        answers = send.send(host, cmd, wait_ack_s=0.3)  # node 0: every answer within the time
        assert decoded(robots.recv(1.0))[0] == "TSC_ESTOP"
    assert [(a.node, a.result, a.accepted) for a in answers] == [(1, "OK", True), (2, "OK", True)]
