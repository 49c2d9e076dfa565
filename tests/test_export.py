"""A run as an MCAP log (lfsmc.export): read back with the mcap reader (and the ROS 2 decoder),
without lfsmc, the topics, the message counts and the values are the record's."""

from __future__ import annotations

import json
import math

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import lfsmc
from lfsmc.export import ROS2_TOPICS, TOPICS, export_mcap, stamps


@pytest.fixture(scope="module")
def run() -> lfsmc.SimulationResult:
    return lfsmc.simulate(lfsmc.Scenario.paper().with_value("sim.t_final", 3.0))


def read(path, ros2: bool = False):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()] if ros2 else [])
        header, summary = reader.get_header(), reader.get_summary()
        messages: dict[str, list] = {}
        if ros2:
            items = reader.iter_decoded_messages(log_time_order=False)
        else:  # JSON: the bytes are the message
            items = (
                (schema, channel, message, message.data)
                for schema, channel, message in reader.iter_messages(log_time_order=False)
            )
        for schema, channel, message, decoded in items:
            messages.setdefault(channel.topic, []).append((schema.name, channel.message_encoding, message, decoded))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return header, summary, messages, metadata


def test_the_foxglove_file_has_every_sample_on_every_topic(run, tmp_path):
    path = tmp_path / "run.mcap"
    counts = export_mcap(run, path)
    header, summary, messages, metadata = read(path)
    n = len(run.t)
    assert set(messages) == set(TOPICS) and header.profile == ""
    for topic, schema in TOPICS.items():
        expected = 4 if topic.endswith("/trail") else n  # t = 0, 1, 2 s and the last sample (3 s)
        assert len(messages[topic]) == counts[topic] == expected, topic
        assert {(m[0], m[1]) for m in messages[topic]} == {(schema, "json")}
    assert sum(summary.statistics.channel_message_counts.values()) == sum(counts.values())
    assert lfsmc.Scenario.from_toml_string(metadata["lfsmc"]["scenario_toml"]) == run.scenario
    assert metadata["lfsmc"]["epoch_ns"] == "0"


def test_the_foxglove_values_are_the_records(run, tmp_path):
    path = tmp_path / "run.mcap"
    export_mcap(run, path, epoch_ns=1_700_000_000_000_000_000)
    _, _, messages, _ = read(path)
    ns = stamps(run.t, 1_700_000_000_000_000_000)
    for who in ("leader", "follower"):
        transforms = messages[f"/{who}/transform"]
        controls = messages[f"/{who}/control"]
        for k in range(len(run.t)):
            record, message = transforms[k][2], json.loads(transforms[k][3])
            assert record.log_time == record.publish_time == ns[k]
            assert (message["timestamp"]["sec"], message["timestamp"]["nsec"]) == divmod(int(ns[k]), 10**9)
            assert (message["parent_frame_id"], message["child_frame_id"]) == ("world", who)
            x, y, theta = run.arrays[who][k]
            assert (message["translation"]["x"], message["translation"]["y"]) == (x, y)
            q = message["rotation"]
            assert q["w"] == math.cos(theta / 2) and q["z"] == math.sin(theta / 2) and q["x"] == q["y"] == 0.0
            control = json.loads(controls[k][3])
            assert [control["v"], control["omega"]] == run.arrays[f"u_{who}"][k].tolist()
            assert control["sigma"] == run.arrays[f"sigma_{who}"][k].tolist()
            assert control["nu"] == run.arrays[f"nu_{who}"][k].tolist()
    formation = [json.loads(m[3]) for m in messages["/formation"]]
    assert [m["d"] for m in formation] == run.d.tolist() and [m["alpha"] for m in formation] == run.alpha.tolist()
    assert [m["det_b"] for m in formation] == run.det_b.tolist()
    assert [m["e_d"] for m in formation] == run.e_eta[:, 0].tolist()
    assert [m["singular"] for m in formation] == run.singular.tolist()
    last_trail = json.loads(messages["/follower/trail"][-1][3])
    positions = [(p["position"]["x"], p["position"]["y"]) for p in last_trail["poses"]]
    assert positions == [tuple(run.follower[k, :2]) for k in [*range(0, len(run.t), 20)]]


def test_the_ros2_file_is_read_by_the_ros2_decoder(run, tmp_path):
    path = tmp_path / "run_ros2.mcap"
    counts = export_mcap(run, path, ros2=True)
    header, _, messages, _ = read(path, ros2=True)
    n = len(run.t)
    assert header.profile == "ros2" and set(messages) == set(ROS2_TOPICS)
    for topic, datatype in ROS2_TOPICS.items():
        assert len(messages[topic]) == counts[topic] == n
        assert {(m[0], m[1]) for m in messages[topic]} == {(datatype, "cdr")}
    ns = stamps(run.t, 0)
    for who in ("leader", "follower"):
        for k, (_, _, record, pose) in enumerate(messages[f"/{who}/pose"]):
            assert record.log_time == ns[k]
            assert (pose.header.stamp.sec, pose.header.stamp.nanosec) == divmod(int(ns[k]), 10**9)
            assert pose.header.frame_id == "world"
            x, y, theta = run.arrays[who][k]
            assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (x, y, 0.0)
            assert (pose.pose.orientation.z, pose.pose.orientation.w) == (math.sin(theta / 2), math.cos(theta / 2))
        twists = [m[3] for m in messages[f"/{who}/cmd_vel"]]
        assert [[t.twist.linear.x, t.twist.angular.z] for t in twists] == run.arrays[f"u_{who}"].tolist()
        assert {t.header.frame_id for t in twists} == {who}
        assert [list(m[3].data) for m in messages[f"/{who}/sigma"]] == run.arrays[f"sigma_{who}"].tolist()
    assert [m[3].data for m in messages["/formation/d"]] == run.d.tolist()
    assert [m[3].data for m in messages["/formation/alpha"]] == run.alpha.tolist()
    assert [m[3].data for m in messages["/formation/det_b"]] == run.det_b.tolist()
    assert [m[3].data for m in messages["/formation/singular"]] == run.singular.tolist()
    tf = messages["/tf"][7][3]
    assert [t.child_frame_id for t in tf.transforms] == ["leader", "follower"]
    assert tf.transforms[1].transform.translation.x == run.follower[7, 0]


@pytest.mark.parametrize(
    "kwargs,message",
    [
        ({"epoch_ns": -1}, r"^epoch_ns: must be an integer >= 0 \[ns\] \(got -1\)$"),
        ({"epoch_ns": 1.5}, r"^epoch_ns: must be an integer"),
        ({"trail_period": 0.0}, r"^trail_period: must be a finite number > 0"),
        ({"frame": ""}, r"^frame: must be a non-empty name"),
    ],
)
def test_bad_options_are_one_line(run, tmp_path, kwargs, message):
    with pytest.raises(lfsmc.ScenarioError, match=message):
        export_mcap(run, tmp_path / "x.mcap", **kwargs)
    assert not (tmp_path / "x.mcap").exists()
