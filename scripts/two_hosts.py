"""Two hosts on one machine: the learning graph split over two network namespaces.

  sudo ./myoe exec python scripts/two_hosts.py main --minutes 5      # the main job, split
  ./myoe exec python scripts/two_hosts.py check                      # can this machine do it?

A "learner host" namespace (replay server + learner) and a "robot host" namespace (sim bridge +
actor) are joined by one veth pair, 192.168.213.1 <-> 192.168.213.2/30. Neither namespace has any
other interface than its loopback and its end of the pair, nor any route but the pair's /30, so
nothing started in them can reach any other address. Every process keeps
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (no multicast) and names the other end's address in
ROS_STATIC_PEERS: rmw_fastrtps then sends its discovery by unicast to 127.0.0.1 and to that
peer, which is exactly how two real hosts find each other without multicast. Fast DDS is held
to UDPv4 (FASTDDS_BUILTIN_TRANSPORTS) so that no data can take the shared-memory shortcut two
namespaces of one machine would allow: everything the halves exchange crosses the veth.

`main` runs the main job's graph (tools/evaluate.py's graph_config: the same task, preset,
episode length, evaluation rounds and demos) this way, with a listener in the learner host that
prints each evaluation round and a summary. `check` says whether namespaces can be made here
(root, or CAP_SYS_ADMIN and CAP_NET_ADMIN, and iproute2's `ip`). The test
test/test_two_hosts.py runs a short point-mass graph through the same functions, and the
listener (`probe`) is what it reads. The namespaces, the veth and every process are removed
however the run ends, Ctrl-C included (the nodes die with the process that started them); only
a SIGKILL of that process leaves the two namespaces, `ip netns del myoe-<its pid>-learner` and
`...-robot` remove them.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

HOSTS = ("learner", "robot")
ADDRESS = {"learner": "192.168.213.1", "robot": "192.168.213.2"}
PREFIX = 30
DEVICE = {"learner": "veth0", "robot": "veth1"}
PEER = {"learner": "robot", "robot": "learner"}


def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def unavailable() -> str:
    """Why two network namespaces cannot be made here ('' when they can): tried, not guessed."""
    if not sys.platform.startswith("linux"):
        return "network namespaces are Linux only"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2) to create network namespaces"
    name = f"myoe-check-{os.getpid()}"
    made = ip("netns", "add", name, check=False)
    if made.returncode != 0:
        return ("cannot create a network namespace (`ip netns add` needs root, or "
                f"CAP_SYS_ADMIN): {made.stderr.strip()}")
    try:
        veth = ip("-n", name, "link", "add", "v0", "type", "veth", "peer", "name", "v1",
                  check=False)
        if veth.returncode != 0:
            return f"cannot create a veth pair in a namespace: {veth.stderr.strip()}"
    finally:
        ip("netns", "del", name, check=False)
    return ""


class Link:
    """The two namespaces and the veth pair between them (a context manager: made on enter,
    deleted on exit, with every process still inside them)."""

    def __init__(self, tag: str = "") -> None:
        tag = tag or str(os.getpid())
        self.ns = {host: f"myoe-{tag}-{host}" for host in HOSTS}

    def __enter__(self) -> Link:
        try:
            self.up()
        except BaseException:
            self.down()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.down()

    def up(self) -> None:
        for host in HOSTS:
            ip("netns", "add", self.ns[host])
        # made inside the learner namespace with its peer inside the robot one: the pair never
        # exists in the machine's own namespace
        ip("-n", self.ns["learner"], "link", "add", DEVICE["learner"], "type", "veth", "peer",
           "name", DEVICE["robot"], "netns", self.ns["robot"])
        for host in HOSTS:
            ns, dev = self.ns[host], DEVICE[host]
            ip("-n", ns, "addr", "add", f"{ADDRESS[host]}/{PREFIX}", "dev", dev)
            ip("-n", ns, "link", "set", "lo", "up")
            ip("-n", ns, "link", "set", dev, "up")
        self.wait_for_carrier()

    def wait_for_carrier(self, timeout_s: float = 20.0) -> None:
        """Until both ends of the pair have their carrier. `ip link set up` returns before it:
        on some kernels the second end reads NO-CARRIER for a moment after, and a participant
        that starts then finds no running interface but loopback, announces only 127.0.0.1 to
        the other host and is never discovered across the pair."""
        deadline = time.monotonic() + timeout_s
        while True:
            states = {host: self.operstate(host) for host in HOSTS}
            if all(state == "UP" for state in states.values()):
                return
            if time.monotonic() > deadline:
                raise RuntimeError(f"the veth pair has no carrier after {timeout_s:.0f} s "
                                   f"(operstate {states})")
            time.sleep(0.05)

    def operstate(self, host: str) -> str:
        return self.link_info(host).get("operstate", "UNKNOWN")

    def link_info(self, host: str, *flags: str) -> dict:
        """`ip -j link show` of `host`'s end of the pair (flags such as -s before it)."""
        shown = ip("-n", self.ns[host], *flags, "-j", "link", "show", "dev", DEVICE[host]).stdout
        return json.loads(shown)[0]

    def down(self) -> None:
        """Kill what still runs in the namespaces, then delete them (the veth goes with them)."""
        for host in HOSTS:
            pids = ip("netns", "pids", self.ns[host], check=False).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            ip("netns", "del", self.ns[host], check=False)

    def exists(self) -> list[str]:
        """The namespaces of this link that still exist."""
        listed = ip("netns", "list", check=False).stdout.split()
        return [ns for ns in self.ns.values() if ns in listed]

    def argv(self, host: str, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.ns[host], *argv]

    def env(self, host: str) -> dict[str, str]:
        """The environment of a process in `host`: discovery by unicast to the other end only."""
        return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                    ROS_STATIC_PEERS=ADDRESS[PEER[host]], FASTDDS_BUILTIN_TRANSPORTS="UDPv4",
                    PYTHONUNBUFFERED="1")

    def counters(self, host: str) -> dict[str, int]:
        """What went through `host`'s network stack: its veth's bytes and packets, and the IP
        counters of packets sent to multicast groups or to addresses without a route."""
        stats = self.link_info(host, "-s")["stats64"]
        out = {"rx_bytes": stats["rx"]["bytes"], "tx_bytes": stats["tx"]["bytes"],
               "rx_packets": stats["rx"]["packets"], "tx_packets": stats["tx"]["packets"]}
        for path, table, keys in (("/proc/net/netstat", "IpExt", ("OutMcastPkts",)),
                                  ("/proc/net/snmp", "Ip", ("OutNoRoutes",))):
            text = subprocess.run(self.argv(host, ["cat", path]), capture_output=True,
                                  text=True, check=True).stdout
            out.update({key: value for key, value in _snmp_table(text, table).items()
                        if key in keys})
        return out


def _snmp_table(text: str, table: str) -> dict[str, int]:
    """One table of /proc/net/snmp or netstat: a header line and a value line, both 'Name: ...'"""
    rows = [line.split()[1:] for line in text.splitlines() if line.startswith(f"{table}:")]
    return {key: int(value) for key, value in zip(rows[0], rows[1])}


def host_of(node_name: str) -> str:
    """Robots and actors (a0/robot, a0/actor, ...) on the robot host; the rest on the learner's."""
    return "robot" if node_name.startswith("a") and "/" in node_name else "learner"


def start_graph(config: dict, link: Link, log_dir: Path):
    """Plan the graph as bringup does (tools/launch.py) and start each node in its host's
    namespace. Returns the launch.Graph: poll_failure() and stop() work on it as on bringup's."""
    from myoe_agent.tools import launch
    from myoe_agent.tools.child_process import die_with_parent

    graph = launch.Graph(config, log_dir=log_dir, check_domain=False)
    log_dir.mkdir(parents=True, exist_ok=True)
    for node in graph.nodes:
        host = host_of(node.name)
        node.log_path = log_dir / f"{node.name.replace('/', '_')}.log"
        with open(node.log_path, "ab") as out:
            node.process = subprocess.Popen(link.argv(host, node.argv), env=link.env(host),
                                            stdout=out, stderr=subprocess.STDOUT,
                                            start_new_session=True,
                                            preexec_fn=die_with_parent())
    return graph


def start_probe(link: Link, out: Path, args: list[str], log: Path) -> subprocess.Popen:
    """The listener (`probe` below) as a process in the learner host."""
    from myoe_agent.tools.child_process import die_with_parent

    argv = [sys.executable, str(Path(__file__).resolve()), "probe", "--out", str(out), *args]
    with open(log, "ab") as handle:
        return subprocess.Popen(link.argv("learner", argv), env=link.env("learner"),
                                stdout=handle, stderr=subprocess.STDOUT, start_new_session=True,
                                preexec_fn=die_with_parent())


# --- the listener, run inside the learner host ---------------------------------------------------

class Probe:
    """Listens to the actor's episode results and the weights, and asks the nodes' stats."""

    def __init__(self, node) -> None:
        from myoe_msgs.msg import EpisodeResult, PolicyWeights
        from myoe_msgs.srv import Stats

        from myoe_robot_interface import qos

        self.node, self.results, self.weights = node, [], {}
        self.stats: dict[str, dict[str, float]] = {}
        self.pending: dict[str, object] = {}
        node.create_subscription(EpisodeResult, "/a0/episode_result", self.on_result, qos.STEPS)
        node.create_subscription(PolicyWeights, "/policy_weights", self.on_weights, qos.LATCHED)
        self.clients = {name: node.create_client(Stats, srv) for name, srv in (
            ("replay", "/replay/stats"), ("learner", "/learner/stats"),
            ("actor", "/a0/actor/stats"))}
        self.request = Stats.Request

    def on_result(self, msg) -> None:
        self.results.append({"mode": msg.mode, "success": bool(msg.success),
                             "length": int(msg.length), "policy_version": int(msg.policy_version),
                             "train_episodes": int(msg.train_episodes)})

    def on_weights(self, msg) -> None:
        self.weights[int(msg.version)] = {"learner_step": int(msg.learner_step),
                                          "payload_bytes": len(msg.payload)}

    def ask(self) -> None:
        """One stats request per node at a time; answers land in self.stats."""
        for name, client in self.clients.items():
            future = self.pending.get(name)
            if future is not None and not future.done():
                continue
            if future is not None and future.result() is not None:
                answer = future.result()
                self.stats[name] = dict(zip(answer.keys, answer.values))
            self.pending[name] = client.call_async(self.request()) \
                if client.service_is_ready() else None

    def snapshot(self) -> dict:
        return {"results": self.results, "weights": self.weights, "stats": self.stats}


def eval_line(results: list[dict], rounds_size: int, last_n: int) -> str:
    evals = [r for r in results if r["mode"] == "eval"]
    done = len(evals) // rounds_size
    round_ = evals[(done - 1) * rounds_size:done * rounds_size]
    last = evals[-last_n:]
    train = [r for r in results if r["mode"] == "train"]
    return (f"[two-hosts] eval round {done} | success {_mean(round_):.2f} | last {len(last)} "
            f"eval: {_mean(last):.2f} | train episodes {len(train)}, train steps "
            f"{sum(r['length'] for r in train)} | policy v{evals[-1]['policy_version']}")


def _mean(rows: list[dict]) -> float:
    return sum(r["success"] for r in rows) / len(rows) if rows else 0.0


def probe_main(args: argparse.Namespace) -> int:
    """Until `episodes` actor episodes are in the replay and the actor runs weights version
    `versions` or later (or for `minutes`), write what was heard to `out` every second."""
    import rclpy

    rclpy.init()
    node = rclpy.create_node("two_hosts_probe")
    probe, out, done = Probe(node), Path(args.out), False
    end = time.monotonic() + (args.minutes * 60 if args.minutes else args.timeout)
    shown = 0
    while time.monotonic() < end and not done:
        stop_at = time.monotonic() + 1.0
        while time.monotonic() < stop_at:
            rclpy.spin_once(node, timeout_sec=0.1)
        probe.ask()
        evals = sum(r["mode"] == "eval" for r in probe.results)
        if args.eval_episodes and evals // args.eval_episodes > shown:
            shown = evals // args.eval_episodes
            print(eval_line(probe.results, args.eval_episodes, args.last_n), flush=True)
        _write_json(out, probe.snapshot())
        stats = probe.stats
        done = not args.minutes and \
            stats.get("replay", {}).get("inserted_episodes", 0) >= args.episodes and \
            stats.get("actor", {}).get("policy_version", 0) >= args.versions
    _write_json(out, dict(probe.snapshot(), reached=done))
    node.destroy_node()
    rclpy.try_shutdown()
    return 0 if done or args.minutes else 1


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data))
    tmp.replace(path)


# --- the main job across the two hosts -------------------------------------------------------

def main_job(args: argparse.Namespace) -> int:
    """The main job's graph with the learner and replay on one host, sim and actor on the other."""
    from myoe_lab import evaluate
    from myoe_lab.expert_demos import prepare_demos
    from myoe_robot_interface.ros_domain import claim_domain_id

    reason = unavailable()
    if reason:
        sys.exit(f"two_hosts: {reason}")
    protocol = evaluate.Protocol(minutes=args.minutes, last_n=20, episode_steps=150,
                                 eval_interval=5, eval_episodes=5, preset=args.preset,
                                 task=args.task, seed=args.seed)
    run_dir = Path(args.run_dir or f"runs/two-hosts-{time.strftime('%Y%m%d-%H%M%S')}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    domain = claim_domain_id()
    demos = prepare_demos(protocol.robot, protocol.task, run_dir / "demos",
                          count=protocol.demos, seed=protocol.seed,
                          max_episode_steps=protocol.episode_steps)
    print(f"[two-hosts] {protocol.preset} on {protocol.task}, ROS_DOMAIN_ID={domain}, learner "
          f"host {ADDRESS['learner']}, robot host {ADDRESS['robot']}; {run_dir}", flush=True)
    with Link() as link:
        graph = start_graph(evaluate.graph_config(protocol, run_dir, demos), link,
                            run_dir / "logs")
        try:
            probe = start_probe(link, run_dir / "probe.json", [
                "--minutes", str(args.minutes), "--eval-episodes", "5", "--last-n", "20"],
                run_dir / "logs" / "probe.log")
            _follow(probe, graph, run_dir / "logs" / "probe.log")
        finally:
            codes = graph.stop()
            counters = {host: link.counters(host) for host in HOSTS}
    summary = summarise(json.loads((run_dir / "probe.json").read_text()), counters, codes)
    (run_dir / "two_hosts.json").write_text(json.dumps(summary, indent=1))
    print("[two-hosts] SUMMARY " + json.dumps(summary), flush=True)
    return 0


def _follow(probe: subprocess.Popen, graph, log: Path) -> None:
    """Echo the probe's lines until it ends or a node dies."""
    seen = 0
    while probe.poll() is None and graph.poll_failure() is None:
        time.sleep(1.0)
        lines = log.read_text().splitlines() if log.exists() else []
        for line in lines[seen:]:
            print(line, flush=True)
        seen = len(lines)
    dead = graph.poll_failure()
    if dead is not None:
        print(f"[two-hosts] node {dead.name} ended:\n{dead.log_tail()}", flush=True)
    if probe.poll() is None:
        probe.kill()


def summarise(heard: dict, counters: dict, codes: dict) -> dict:
    results, stats = heard["results"], heard["stats"]
    evals = [r for r in results if r["mode"] == "eval"]
    return {"train_episodes": sum(r["mode"] == "train" for r in results),
            "train_env_steps": sum(r["length"] for r in results if r["mode"] == "train"),
            "eval_episodes": len(evals), "success_last_20": _mean(evals[-20:]),
            "learner_updates": stats.get("learner", {}).get("updates", 0),
            "replay_inserted_episodes": stats.get("replay", {}).get("inserted_episodes", 0),
            "actor_policy_version": stats.get("actor", {}).get("policy_version", 0),
            "link": counters, "exit_codes": codes}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("check", help="say whether network namespaces can be made here")
    job = sub.add_parser("main", help="the main job across two namespaces")
    job.add_argument("--minutes", type=float, default=5.0)
    job.add_argument("--preset", default="cpu")
    job.add_argument("--task", default="button-press-v3")
    job.add_argument("--seed", type=int, default=0)
    job.add_argument("--run-dir", default="")
    probe = sub.add_parser("probe", help="(inside the learner host) the listener")
    probe.add_argument("--out", required=True)
    probe.add_argument("--episodes", type=int, default=0)
    probe.add_argument("--versions", type=int, default=0)
    probe.add_argument("--timeout", type=float, default=300.0)
    probe.add_argument("--minutes", type=float, default=0.0)
    probe.add_argument("--eval-episodes", type=int, default=0)
    probe.add_argument("--last-n", type=int, default=20)
    args = parser.parse_args(argv)
    if args.command == "check":
        reason = unavailable()
        print(reason or "two network namespaces and a veth pair can be made here")
        return 1 if reason else 0
    return main_job(args) if args.command == "main" else probe_main(args)


if __name__ == "__main__":
    sys.exit(main())
