"""Recorder -> bag -> converter -> episode file, without DDS: the loaded episodes equal what was
published, labels and mask follow the reference procedure, and the bags are real rosbag2 MCAP
bags that rosbags and mcap + mcap-ros2-support read (with Jazzy's RIHS01 hashes)."""

import json
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_share_directory
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from ruamel.yaml import YAML

from myoe_agent.bags import converter, synthetic, typestore
from myoe_agent.bags.recording import RecorderOptions
from myoe_agent.core.data.episode_io import load_episode
from myoe_robot_interface import conversions
from myoe_robot_interface.spec import RobotSpec

SPEC = synthetic.small_spec()


def expected_episode(stream):
    """The columns a converter must produce for one lockstep stream (before labels)."""
    rows = [conversions.observation_to_arrays(m) for r, _, m in stream if r == "observation"]
    actions = [np.asarray(m.values, np.float32) for r, _, m in stream if r == "action"]
    episode = {k: np.stack([row[k] for row in rows]) for k in rows[0]}
    episode["action"] = np.zeros((len(rows), SPEC.action_dim), np.float32)
    episode["action"][:len(actions)] = actions
    return episode


def three_episodes():
    return [synthetic.episode_stream(SPEC, 10, 12, seed=1, success_from=7, start_ns=10**10),
            synthetic.episode_stream(SPEC, 11, 9, seed=2, start_ns=2 * 10**10),  # a failure
            synthetic.episode_stream(SPEC, 12, 6, seed=3, success_from=6, start_ns=3 * 10**10,
                                     terminal=True)]


@pytest.fixture
def bag(tmp_path):
    streams = three_episodes()
    synthetic.record(tmp_path / "demo", SPEC, [m for s in streams for m in s])
    return tmp_path / "demo", streams


def test_converted_episodes_equal_what_was_published(bag, tmp_path):
    path, streams = bag
    report = converter.convert_bag(path, tmp_path / "out", progress=False)
    assert report.truncated == [] and report.warnings == []
    assert [f.name for f in report.files] == [f"demo_ep{i:03d}.safetensors" for i in range(3)]
    for file, stream in zip(report.files, streams):
        episode, meta = load_episode(file)
        want = expected_episode(stream)
        for key, value in want.items():
            np.testing.assert_array_equal(episode[key], value, err_msg=key)
        steps = len(want["reward"])
        assert episode["is_first"].tolist() == [True] + [False] * (steps - 1)
        assert episode["is_last"].tolist() == [False] * (steps - 1) + [True]
        assert episode["is_expert"].all()
        np.testing.assert_array_equal(episode["has_succeeded"],
                                      np.logical_or.accumulate(want["success"]))
        assert meta["source_bag"] == "demo" and meta["is_expert"] is True
        assert (meta["robot"], meta["task"]) == ("synthetic", "reach")
    assert load_episode(report.files[2])[0]["is_terminal"].tolist()[-2:] == [False, True]


def test_expert_mask_follows_the_reference_procedure(bag):
    # Expert episodes are always imitable: rho_0 = 0 and rho_t = 1 after it, successful or not,
    # so the paper's mask m_t = clip(sign(rho_t), 0, 1) is 0 at t = 0 and 1 elsewhere.
    report = converter.read_episodes(bag[0], progress=False)
    for converted in report.episodes:
        rho = converted.episode["rho"]
        mask = np.clip(np.sign(rho), 0, 1)
        assert rho[0] == 0 and mask.tolist() == [0.0] + [1.0] * (len(rho) - 1)
    own = converter.read_episodes(bag[0], is_expert=False, progress=False).episodes
    failed = own[1].episode  # not an expert, never succeeded: negative labels after t = 0
    assert (failed["rho"][1:] < 0).all() and not failed["is_expert"].any()
    steps = len(failed["rho"])
    np.testing.assert_allclose(failed["rho"][-1], -1.0)
    np.testing.assert_allclose(failed["rho"][1], -(0.97 ** (steps - 2)), rtol=1e-6)


def test_bags_read_back_with_rosbags(bag):
    path, streams = bag
    sent = [m for s in streams for r, _, m in s if r == "observation"]
    with AnyReader([path]) as reader:
        got = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
               if c.topic == "/observation"]
        digests = {c.msgtype: c.digest for c in reader.connections}
    assert [(m.episode_id, m.step) for m in got] == [(m.episode_id, m.step) for m in sent]
    np.testing.assert_array_equal(got[5].state, np.asarray(sent[5].state, np.float32))
    np.testing.assert_array_equal(got[5].images[0].data, np.frombuffer(
        bytes(sent[5].images[0].data), np.uint8))
    assert digests == {t: rosidl_hash(t) for t in digests}


def test_bags_read_back_with_mcap_ros2(bag):
    path, streams = bag
    sent = [m for s in streams for r, _, m in s if r == "action"]
    got = []
    for file in sorted(path.glob("*.mcap")):
        with open(file, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            assert reader.get_header().profile == "ros2"
            for schema, channel, _, msg in reader.iter_decoded_messages(topics=["/action"]):
                assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
                got.append(msg)
    assert len(got) == len(sent)
    for a, b in zip(got, sent):
        assert (a.episode_id, a.step) == (b.episode_id, b.step)
        np.testing.assert_array_equal(np.asarray(a.values, np.float32),
                                      np.asarray(b.values, np.float32))


def rosidl_hash(msgtype: str) -> str:
    package, _, name = msgtype.split("/")
    path = Path(get_package_share_directory(package)) / "msg" / f"{name}.json"
    hashes = json.loads(path.read_text())["type_hashes"]
    return next(h["hash_string"] for h in hashes if h["type_name"] == msgtype)


@pytest.mark.parametrize("msgtype", ["myoe_msgs/msg/Observation", "myoe_msgs/msg/Action",
                                     "myoe_msgs/msg/RobotSpec", "sensor_msgs/msg/JointState",
                                     "sensor_msgs/msg/Image"])
def test_type_hashes_match_the_rosidl_build(msgtype):
    _, rihs01 = typestore.definition(typestore.default_typestore(), msgtype)
    assert rihs01 == rosidl_hash(msgtype)


def check_rosbag2_metadata(bag: Path) -> dict:
    """The keys and types rosbag2 (Jazzy, version 9) requires when it decodes metadata.yaml."""
    text = (bag / "metadata.yaml").read_text()
    info = YAML(typ="safe").load(text)["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert isinstance(info["duration"]["nanoseconds"], int)
    assert isinstance(info["starting_time"]["nanoseconds_since_epoch"], int)
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert isinstance(info["ros_distro"], str)
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in info["custom_data"].items())
    files = info["files"]
    assert [f["path"] for f in files] == info["relative_file_paths"]
    assert all((bag / f["path"]).is_file() for f in files)
    assert sum(f["message_count"] for f in files) == info["message_count"]
    topics = info["topics_with_message_count"]
    assert sum(t["message_count"] for t in topics) == info["message_count"]
    for topic in topics:
        meta = topic["topic_metadata"]
        assert set(meta) == {"name", "type", "serialization_format", "offered_qos_profiles",
                             "type_description_hash"}
        assert meta["serialization_format"] == "cdr"
        assert isinstance(meta["offered_qos_profiles"], list)
        assert meta["type_description_hash"] == rosidl_hash(meta["type"])
    end = max(f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"]
              for f in files)
    assert info["starting_time"]["nanoseconds_since_epoch"] + info["duration"][
        "nanoseconds"] == end
    return info


def test_metadata_is_valid_rosbag2_v9(bag):
    info = check_rosbag2_metadata(bag[0])
    episodes = json.loads(info["custom_data"]["myoe.episodes"])
    assert [(e["episode_id"], e["last_step"], e["complete"]) for e in episodes] == [
        (10, 12, True), (11, 9, True), (12, 6, True)]
    assert RobotSpec.from_dict(json.loads(info["custom_data"]["myoe.spec"])) == SPEC


def test_success_cut_ends_episodes_soon_after_success(tmp_path):
    streams = three_episodes()
    options = RecorderOptions(steps_after_success=2, close_delay_s=0.0)
    synthetic.record(tmp_path / "cut", SPEC, [m for s in streams for m in s], options)
    report = converter.read_episodes(tmp_path / "cut", progress=False)
    lengths = [len(e.episode["reward"]) for e in report.episodes]
    assert lengths == [10, 10, 7]  # success at 7 -> rows 0..9; no success; success at 6 = last
    first = report.episodes[0].episode
    assert first["is_last"][-1] and not first["is_terminal"].any()
    want = expected_episode(streams[0])
    np.testing.assert_array_equal(first["state"], want["state"][:10])
    np.testing.assert_array_equal(first["action"][:9], want["action"][:9])
    assert not first["action"][9].any()  # the last row's action is zeros


def test_skip_episodes_leaves_out_the_first_ones(tmp_path):
    options = RecorderOptions(skip_episodes=2, close_delay_s=0.0)
    synthetic.record(tmp_path / "skip", SPEC, [m for s in three_episodes() for m in s], options)
    report = converter.read_episodes(tmp_path / "skip", progress=False)
    assert [c.metadata["episode_id"] for c in report.episodes] == [12]


def test_service_boundaries_record_between_start_and_stop(tmp_path):
    from rclpy.serialization import serialize_message

    from myoe_agent.bags.recording import Recorder, bag_custom_data
    from myoe_agent.bags.writer import EpisodeBagWriter

    stream = synthetic.episode_stream(SPEC, 4, 20, seed=5, success_from=15)
    writer = EpisodeBagWriter(tmp_path / "teach", {"/observation": typestore.OBSERVATION,
                                                   "/action": typestore.ACTION},
                              custom_data=bag_custom_data(SPEC, synthetic.TOPICS))
    recorder = Recorder(writer, RecorderOptions(boundaries="service", close_delay_s=0.0))
    for role, stamp, msg in stream:
        if role == "observation" and msg.step == 5:
            assert recorder.start()[0]
        if role == "observation" and msg.step == 12:
            assert recorder.stop(stamp)[0]
        fields = synthetic.observation_fields(msg) if role == "observation" else \
            synthetic.action_fields(msg)
        handler = recorder.on_observation if role == "observation" else recorder.on_action
        handler(fields, synthetic.TOPICS[role], stamp, serialize_message(msg))
        recorder.tick(stamp)
    recorder.close()
    (converted,) = converter.read_episodes(tmp_path / "teach", progress=False).episodes
    episode = converted.episode
    want = expected_episode(stream)
    np.testing.assert_array_equal(episode["state"], want["state"][5:12])  # steps 5..11
    assert episode["is_first"].tolist() == [True] + [False] * 6 and episode["reward"][0] == 0
    assert episode["is_last"][-1] and converted.metadata["end"] == "stop_service"


def test_a_crash_mid_episode_keeps_the_completed_episodes(tmp_path):
    streams = three_episodes()
    partial = streams[2][:7]  # the third episode is cut off by the "crash"
    recorder = synthetic.record(tmp_path / "crash", SPEC,
                                [m for s in streams[:2] for m in s] + partial, close=False)
    assert recorder.writer.episode_open  # never closed: the process died here
    report = converter.read_episodes(tmp_path / "crash", progress=False)
    assert [c.metadata["episode_id"] for c in report.episodes] == [10, 11]
    assert any("never finished" in w for w in report.warnings)
    check_rosbag2_metadata(tmp_path / "crash")


def test_state_only_conversion_drops_the_cameras(bag, tmp_path):
    import dataclasses

    from myoe_agent.tools.bag_to_episodes import convert_bags

    files = convert_bags([bag[0]], tmp_path / "s", limit=2, progress=False)  # default: state
    assert [f.name for f in files] == ["demo_ep000.safetensors", "demo_ep001.safetensors"]
    episode, meta = load_episode(files[0])
    assert "image/front" not in episode and meta["spec"]["camera_names"] == []
    np.testing.assert_array_equal(episode["state"], expected_episode(bag[1][0])["state"])
    state_only = dataclasses.replace(SPEC, camera_names=())
    report = converter.read_episodes(bag[0], state_only, progress=False)
    assert all("image/front" not in c.episode for c in report.episodes)
    (kept,) = convert_bags([bag[0]], tmp_path / "i", limit=1, cameras=None, progress=False)
    assert load_episode(kept)[0]["image/front"].shape == (13, 8, 8, 3)
