"""`tsc-log export --mcap` on every demo run, read back with the `mcap` reader (and its protobuf decoder).

Counts per topic against the bus log, poses against the log's own TSC_POSE frames, the scene's
clients against summary.json, and the last H against H recomputed here from the last poses."""
import json
import math
import subprocess
import sys
from collections import Counter
from pathlib import Path

import can
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from conftest import RUNS, run_dir
from tsc_tools import proto

TSC_LOG = Path(sys.executable).parent / "tsc-log"


def H_of(clients, poses, speeds):
    """H recomputed here, independently of tsc_tools.coverage."""
    return sum(w * min(math.hypot(x - p[0], y - p[1]) / v for p, v in zip(poses, speeds)) for x, y, w in clients)


@pytest.fixture(scope="module", params=RUNS)
def exported(request, tmp_path_factory):
    run = run_dir(request.param)
    out = tmp_path_factory.mktemp("mcap") / f"{request.param}.mcap"
    done = subprocess.run([str(TSC_LOG), "export", str(run), "--mcap", str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    frames = list(can.LogReader(str(run / "bus.log")))
    decoded = [(m.timestamp, *proto.decode(m.arbitration_id, bytes(m.data))) for m in frames]
    with out.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    messages, protobuf, decoders = [], DecoderFactory(), {}
    with out.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):  # as written
            if channel.message_encoding == "json":
                value = json.loads(message.data)
            else:
                if schema.id not in decoders:
                    decoders[schema.id] = protobuf.decoder_for(channel.message_encoding, schema)
                value = decoders[schema.id](message.data)
            messages.append((channel.topic, schema.name, message.log_time, value))
    return dict(run=run, frames=frames, decoded=decoded, summary=summary, metadata=metadata, messages=messages,
                json=json.loads((run / "summary.json").read_text()), stderr=done.stderr)


def test_message_counts_match_the_bus_log(exported):
    topics = Counter(t for t, *_ in exported["messages"])
    stats = exported["summary"].statistics
    assert stats.message_count == len(exported["messages"])
    assert topics["/can/frames"] == len(exported["frames"]) > 100
    per_message = Counter(name for _, name, _, _ in exported["decoded"])
    for name, n in per_message.items():
        assert topics[f"/tsc/{name}"] == n, name
    poses = Counter(node for _, name, node, _ in exported["decoded"] if name == "TSC_POSE")
    assert poses and all(topics[f"/robot/{node}/pose"] == n for node, n in poses.items())
    assert topics["/field/scene"] >= 3 and topics["/fleet/coverage"] >= 1
    schemas = {t: s for t, s, _, _ in exported["messages"]}
    assert schemas["/robot/1/pose"] == "foxglove.PoseInFrame" and schemas["/field/scene"] == "foxglove.SceneUpdate"
    assert schemas["/can/frames"] == "tsc.CanFrame" and schemas["/tsc/TSC_STATUS"] == "tsc.TSC_STATUS"
    assert json.loads(exported["metadata"]["summary"]["summary.json"]) == exported["json"]


def test_poses_and_frames_are_the_bus_logs(exported):
    source = [(t, node, v) for t, name, node, v in exported["decoded"] if name == "TSC_POSE"]
    written = [(log_time, topic, value) for topic, _, log_time, value in exported["messages"]
               if topic.startswith("/robot/")]
    assert len(source) == len(written)
    for i in (0, len(source) // 2, len(source) - 1):  # first, middle and last pose of the run
        t, node, v = source[i]
        log_time, topic, pose = written[i]
        assert topic == f"/robot/{node}/pose" and log_time == round(t * 1e9)
        assert pose.frame_id == "field"
        assert (pose.pose.position.x, pose.pose.position.y) == (v["X_m"], v["Y_m"])
        q = pose.pose.orientation
        assert math.isclose(2 * math.atan2(q.z, q.w), v["Theta_rad"], abs_tol=1e-9)
    raw = [value for topic, _, _, value in exported["messages"] if topic == "/can/frames"]
    for frame, rec in zip(exported["frames"], raw):
        assert rec["id"] == frame.arbitration_id and bytes.fromhex(rec["data"]) == bytes(frame.data)
        assert rec["error"] == ""


def test_scene_and_coverage_follow_the_last_poses(exported):
    clients = [tuple(c) for c in exported["json"]["clients"]]
    last_scene = [v for topic, _, _, v in exported["messages"] if topic == "/field/scene"][-1]
    by_id = {e.id: e for e in last_scene.entities}
    assert len(by_id["clients"].spheres) == len(clients)
    last_pose, speed, radius = {}, {}, {}
    for _, name, node, v in exported["decoded"]:
        if name == "TSC_POSE":
            last_pose[node] = (v["X_m"], v["Y_m"])
        elif name == "TSC_ROBOT_HEARTBEAT":
            speed[node] = v["Speed_m_s"]
        elif name == "TSC_STATUS":
            radius[node] = v.get("Radius_m") or 0.177  # the Kobuki's where the DBC has no Radius_m
    nodes = sorted(last_pose)
    for node in nodes:
        cylinder = by_id[f"robot/{node}"].cylinders[0]
        assert (cylinder.pose.position.x, cylinder.pose.position.y) == last_pose[node]
        assert math.isclose(cylinder.size.x, 2 * radius[node])
    cov = [v for topic, _, _, v in exported["messages"] if topic == "/fleet/coverage"][-1]
    H = H_of(clients, [last_pose[n] for n in nodes], [speed[n] for n in nodes])
    assert math.isclose(cov["H_s"], H, rel_tol=1e-9)
    assert math.isclose(cov["mean_arrival_s"], H / sum(w for _, _, w in clients), rel_tol=1e-9)
    assert sum(cov["clients_per_robot"].values()) == len(clients)
    # The dispatcher's H at its final poses (summary.json), from the same bus: within 0.1 %.
    assert math.isclose(cov["H_s"], exported["json"]["H_final_s"], rel_tol=1e-3)
    print(f"\n{exported['run'].name}: {exported['stderr'].strip()}")
