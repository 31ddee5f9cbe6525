"""The demonstration path over real DDS, up to the replay server: a stand-in robot (bridge +
expert) publishes lockstep episodes, record_demo writes the bag, bag_to_episodes converts it, and
the replay server loads the files as expert episodes (demo_paths): what it serves equals what
was published, with expert flags and the preference mask. (The chain from the real sim bridge
and scripted expert is in test_demos_sim.py.)"""

import json

import numpy as np
from myoe_msgs.srv import Sample, Stats
from rclpy.parameter import Parameter
from test_record_demo import SPEC, FakeRobot

from myoe_agent.bags import synthetic
from myoe_agent.nodes.record_demo import RecordDemoNode
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_agent.tools.bag_to_episodes import convert_bags


def test_published_demos_reach_the_replay_server(ros, tmp_path):
    robot = FakeRobot(ros)
    params = [Parameter("output", value=str(tmp_path / "bag")),
              Parameter("max_episodes", value=2), Parameter("close_delay_s", value=0.2)]
    recorder = ros.add(RecordDemoNode(context=ros.context, parameter_overrides=params))
    ros.spin_until(lambda: recorder.recorder is not None, 15, "the recorder to open its bag")
    robot.wait_for()
    streams = [synthetic.episode_stream(SPEC, e, 12, seed=e, success_from=8) for e in (0, 1)]
    robot.play(streams[0] + streams[1])
    ros.spin_until(recorder.finished.done, 20, "two recorded episodes")

    files = convert_bags([tmp_path / "bag"], tmp_path / "demos", cameras=None, progress=False)
    assert len(files) == 2
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC.to_dict()))
    replay = ros.add(ReplayServerNode(context=ros.context, parameter_overrides=[
        Parameter("directory", value=str(tmp_path / "replay")),
        Parameter("spec_file", value=str(spec_file)),
        Parameter("demo_paths", value=[str(tmp_path / "demos")]),
        Parameter("samples_per_insert", value=0.0), Parameter("min_size_to_sample", value=1)]))
    assert replay.failed is None
    client = robot.node.create_client(Stats, "replay/stats")
    answer = ros.call(client, Stats.Request())
    stats = dict(zip(answer.keys, answer.values))
    assert stats["expert_episodes"] == 2 and stats["steps"] == 26  # rows: 2 x 13

    sampler = robot.node.create_client(Sample, "replay/sample")
    answer = ros.call(sampler, Sample.Request(table="positive", batch_size=8,
                                              sequence_length=5, timeout_s=0.0))
    assert answer.ready, answer.message
    from myoe_agent import tensor_conversions
    batch = tensor_conversions.tensors_to_arrays(answer.batch.tensors)
    published = {}
    for stream in streams:
        for role, _, msg in stream:
            if role == "observation":
                published[np.asarray(msg.state, np.float32).tobytes()] = msg
    for b in range(8):
        for t in range(5):
            if "valid" in batch and not batch["valid"][b, t]:
                continue
            msg = published[batch["state"][b, t].tobytes()]  # every row is a published one
            np.testing.assert_array_equal(batch["image/front"][b, t], np.frombuffer(
                bytes(msg.images[0].data), np.uint8).reshape(8, 8, 3))
            assert batch["success"][b, t] == msg.success
            assert batch["is_expert"][b, t]
            assert batch["rho"][b, t] == (0.0 if msg.step == 0 else 1.0)  # mask: 0 at t=0
