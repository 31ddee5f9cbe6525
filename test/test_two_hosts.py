"""Across machines: the learner and replay server on one "host", the sim bridge and actor on
another, two network namespaces joined by a veth pair (scripts/two_hosts.py).

Inside the namespaces discovery must reach the other end of the pair, which LOCALHOST alone
would not: each process keeps ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (no multicast) and names
the other end's address in ROS_STATIC_PEERS. That is allowed here because neither namespace has
any interface but its loopback and its end of the pair, nor any route but the pair's /30:
nothing started in them can send to an address outside the pair, and the test checks that no
packet went to a multicast group or to an address without a route. Everything outside the
namespaces (this test process included) keeps LOCALHOST and no static peers.

The graph is the point mass with the tiny preset (as test_bringup). What must cross the link:
the robot's spec (learner and replay server ask the robot host's get_spec), the actor's
episodes into the replay server, the learner's weights into the actor, and the stats the
learner-host listener asks of the actor. Fast DDS is held to UDPv4, so all of it goes through
the veth, whose byte counters must show at least the weights the actor applied.

Skips, with the reason, where namespaces cannot be made (no root or CAP_SYS_ADMIN, no `ip`).
Every process, both namespaces and the veth are removed however the test ends (a failed
assertion, an error, pytest's timeout)."""

from __future__ import annotations

import importlib.util
import json
import os
import time
from pathlib import Path

import pytest

from myoe_lab.expert_demos import prepare_demos

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
EPISODE_STEPS = 40
EPISODES = 6        # actor episodes the replay server must have stored
VERSIONS = 3        # the actor must run weights version >= 3: the learner publishes version 1
PRETRAIN = 12       # at the end of pretraining (update 12), then at every 5th update (15, 20,
PUBLISH_EVERY = 5   # ...), so version 3 comes after at least 20 updates, 8 of them online
MIN_UPDATES = 20
AGENT_CONFIG = json.dumps({"behaviour.imag_starts": 64, "runtime.pretrain_updates": PRETRAIN,
                           "runtime.demo_fraction": 0.25, "runtime.train_ratio": 8.0})


def load_two_hosts():
    spec = importlib.util.spec_from_file_location("two_hosts", ROOT / "scripts" / "two_hosts.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


two_hosts = load_two_hosts()


def graph_config(tmp_path: Path, demos: Path) -> dict:
    return {
        "run_dir": str(tmp_path / "run"), "num_actors": 1,
        "agent": {"preset": "tiny", "config_overrides": AGENT_CONFIG},
        "robot": {"parameters": {"robot": "pointmass", "task": "reach", "seed": 1,
                                 "max_episode_steps": EPISODE_STEPS}},
        "actor": {"parameters": {"eval_interval": 3, "eval_episodes": 1}},
        "replay_server": {"parameters": {"demo_paths": [str(demos)], "min_size_to_sample": 64}},
        "learner": {"parameters": {"publish_every": PUBLISH_EVERY, "log_every_s": 5.0,
                                   "checkpoint_every_s": 3600.0, "tensorboard": False}},
    }


def run_split_graph(tmp_path: Path, link, demos: Path) -> tuple[dict, dict, dict]:
    """Start both halves and the listener; wait for the listener (it ends once EPISODES and
    VERSIONS are reached, or after its timeout) or a dead node; stop everything."""
    logs, heard = tmp_path / "logs", tmp_path / "probe.json"
    graph = two_hosts.start_graph(graph_config(tmp_path, demos), link, logs)
    probe = None
    try:
        probe = two_hosts.start_probe(link, heard, [
            "--episodes", str(EPISODES), "--versions", str(VERSIONS), "--timeout", "200"],
            logs / "probe.log")
        while probe.poll() is None and graph.poll_failure() is None:
            time.sleep(0.5)
        dead = graph.poll_failure()
        assert dead is None, f"node {dead.name} ended:\n{dead.log_tail(20)}"
        assert probe.returncode == 0, "the listener did not hear enough in 200 s:\n" + \
            _tails(graph, logs / "probe.log")
    finally:
        if probe is not None and probe.poll() is None:
            probe.kill()
            probe.wait(timeout=10)
        codes = graph.stop(grace_s=20.0)
        counters = {host: link.counters(host) for host in two_hosts.HOSTS}
    return json.loads(heard.read_text()), counters, codes


def _tails(graph, probe_log: Path) -> str:
    parts = [f"--- {n.name}\n{n.log_tail(6)}" for n in graph.nodes]
    return "\n".join(parts + [f"--- probe\n{probe_log.read_text()[-2000:]}"])


@pytest.fixture
def link():
    reason = two_hosts.unavailable()
    if reason:
        pytest.skip(f"two hosts need network namespaces: {reason}")
    made = two_hosts.Link(f"t{os.getpid()}")  # unique among the sessions running now
    with made:
        yield made
    assert not made.exists(), "a namespace of the test outlived it"


def test_actor_host_and_learner_host_learn_over_a_private_link(tmp_path, link):
    demos = prepare_demos("pointmass", "reach", tmp_path / "demos", count=5, seed=0,
                          max_episode_steps=EPISODE_STEPS)
    heard, counters, codes = run_split_graph(tmp_path, link, demos)
    replay, actor, learner = (heard["stats"][k] for k in ("replay", "actor", "learner"))
    print(json.dumps({"replay": replay, "actor": actor, "learner": learner, "link": counters,
                      "weights": heard["weights"]}))  # shown with -s, or when the test fails

    # episodes from the robot host reached the learner host's replay server, whole
    assert replay["inserted_episodes"] >= EPISODES
    assert replay["rejected_chunks"] == 0 and replay["expert_episodes"] == 5
    assert actor["chunks_refused"] == 0 and actor["chunks_failed"] == 0
    train = [r for r in heard["results"] if r["mode"] == "train"]
    assert len(train) >= EPISODES - 1, "the actor's episode results crossed to the listener"
    # weights from the learner host reached the actor, after enough updates
    version = int(actor["policy_version"])
    assert version >= VERSIONS and actor["weights_refused"] == 0
    # the newest publication the listener heard of those the actor may have applied (each
    # version's learner_step is at least the one before's)
    published = heard["weights"][str(max(int(v) for v in heard["weights"] if int(v) <= version))]
    assert published["learner_step"] >= MIN_UPDATES
    assert learner["updates"] >= published["learner_step"]

    # all of it went through the veth, and nothing anywhere else
    weights_bytes = published["payload_bytes"] * actor["weights_applied"]
    assert counters["robot"]["rx_bytes"] >= weights_bytes > 0
    assert counters["learner"]["rx_bytes"] > 0 and counters["learner"]["tx_bytes"] > 0
    for host in two_hosts.HOSTS:
        assert counters[host]["OutMcastPkts"] == 0, f"{host}: multicast was sent"
        assert counters[host]["OutNoRoutes"] == 0, f"{host}: something tried another address"
    assert all(code is not None for code in codes.values()), codes
