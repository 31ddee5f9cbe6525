"""The whole demonstration chain over real DDS with the real simulator: scripted_expert ->
sim_bridge -> record_demo (three processes started by record_demos) -> bag -> bag_to_episodes ->
replay server, for one short Meta-World episode. A listener node in this process collects what
the bridge and the expert published; the replay server's expert episode must equal it."""

import json
import os
import threading

import numpy as np
import pytest
from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import Sample
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from myoe_agent.bags import converter
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_agent.tools import record_demos
from myoe_agent.tools.bag_to_episodes import convert_bags

pytest.importorskip("myoe_sim_bridge.sim_bridge_node")
pytest.importorskip("myoe_sim_bridge.expert_node")

# Deep reader queues and raw (undecoded) callbacks, so the listener never falls behind.
QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.mark.slow
def test_scripted_expert_demo_reaches_the_replay_server(ros, tmp_path):
    namespace = f"/record_demos_{os.getpid()}"
    listener = ros.node("listener")
    raw = {"observation": [], "action": []}
    listener.create_subscription(Observation, f"{namespace}/observation",
                                 raw["observation"].append, QOS, raw=True)
    listener.create_subscription(Action, f"{namespace}/action", raw["action"].append, QOS,
                                 raw=True)
    bag = tmp_path / "bag"
    result = {}
    args = ["--robot", "metaworld", "--task", "button-press-v3", "--episodes", "1",
            "--seed", "3", "--steps-after-success", "2", "--extra-episodes", "1",
            "--warmup-episodes", "5",  # this listener must match the expert's publisher too
            "--max-episode-steps", "150", "--out", str(bag), "--timeout", "240"]
    worker = threading.Thread(target=lambda: result.update(rc=record_demos.main(args)))
    worker.start()
    ros.spin_until(lambda: not worker.is_alive(), 300, "record_demos to finish")
    assert result["rc"] == 0
    seen = {role: [deserialize_message(data, kind) for data in raw[role]]
            for role, kind in (("observation", Observation), ("action", Action))}

    report = converter.read_episodes(bag, progress=False)
    assert report.truncated == [] and len(report.episodes) == 1
    episode_id = report.episodes[0].metadata["episode_id"]
    observations = [m for m in seen["observation"] if m.episode_id == episode_id]
    actions = {m.step: np.asarray(m.values, np.float32) for m in seen["action"]
               if m.episode_id == episode_id}
    rows = len(report.episodes[0].episode["reward"])
    assert observations[0].is_first and observations[rows - 1].success
    files = convert_bags([bag], tmp_path / "demos", cameras=None, progress=False)
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(report.spec.to_dict()))
    ros.add(ReplayServerNode(context=ros.context, parameter_overrides=[
        Parameter("directory", value=str(tmp_path / "replay")),
        Parameter("spec_file", value=str(spec_file)),
        Parameter("demo_paths", value=[str(f) for f in files]),
        Parameter("samples_per_insert", value=0.0), Parameter("min_size_to_sample", value=1)]))
    sampler = listener.create_client(Sample, "replay/sample")
    answer = ros.call(sampler, Sample.Request(table="positive", batch_size=1,
                                              sequence_length=rows, timeout_s=0.0))
    assert answer.ready, answer.message
    from myoe_agent import tensor_conversions
    arrays = tensor_conversions.tensors_to_arrays(answer.batch.tensors)
    batch = {k: v[0] for k, v in arrays.items()}
    for t, msg in enumerate(observations[:rows]):
        np.testing.assert_array_equal(batch["state"][t], np.asarray(msg.state, np.float32))
        assert batch["reward"][t] == np.float32(msg.reward)
        assert (batch["success"][t], batch["is_first"][t]) == (msg.success, msg.is_first)
        want = report.spec.clip_action(actions[msg.step]) if t < rows - 1 else \
            np.zeros(report.spec.action_dim, np.float32)
        np.testing.assert_array_equal(batch["action"][t], want)
    assert batch["is_last"][rows - 1] and not batch["is_terminal"].any()
    assert batch["is_expert"].all() and batch["rho"][0] == 0 and (batch["rho"][1:] == 1).all()
