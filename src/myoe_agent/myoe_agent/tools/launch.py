"""Starts the learning graph as separate processes (`ros2 launch` is not installable here).

A graph description (the bringup YAML, see config/bringup_*.yaml):

  run_dir: runs/button-press-v3        # learner checkpoints/metrics, replay storage, logs
  num_actors: 1                        # each actor gets its own robot, in namespace /a<i>
  num_envs: 1                          # environments each sim bridge steps at once (batched)
  agent: {preset: cpu, agent: myoe}    # given to every actor and the learner alike
  robot: {package: myoe_sim_bridge, executable: sim_bridge, parameters: {...}}
  actor: {parameters: {...}}
  replay_server: {parameters: {...}}
  learner: {parameters: {...}}

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. Stopping sends SIGINT to every
node (so each saves its state), then escalates to SIGTERM and SIGKILL after grace periods.

Every node dies with the launcher however the launcher ends, SIGKILL included: each is started
with prctl(PR_SET_PDEATHSIG, SIGKILL) (tools/child_process.py), so a killed bringup, evaluate or
test session leaves no node behind to talk to the next graph in its ROS domain. (The kernel ties
a child to the *thread* that started it: start a graph from the main thread, or from a thread
that outlives it.) Only `stop()` gives the nodes the chance to save.

Before it starts anything, a graph looks for nodes already in its ROS domain (4 s of
discovery, `foreign_nodes`) and refuses with their names (ForeignNodesError) if there are any it
did not start, other than the rclpy nodes of the launching process itself (an evaluate
listener, a test's watcher). `Graph(check_domain=False)` (bringup: --allow-other-nodes) skips
the check, for nodes that belong with the graph.
"""

from __future__ import annotations

import copy
import gc
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from myoe_agent.core.conf.train_ratio import TrainRatioMismatch, graph_replay_ratio
from myoe_agent.core.runtime.agent_choice import AgentChoice
from myoe_agent.tools.child_process import die_with_parent

SECTIONS = ("run_dir", "num_actors", "num_envs", "agent", "robot", "actor", "replay_server",
            "learner")


class GraphConfigError(ValueError):
    """The bringup YAML is incomplete or inconsistent."""


class ForeignNodesError(RuntimeError):
    """The ROS domain already has nodes this graph did not start: they would hear it and talk
    to it (an actor taking another robot's observations, leftovers of a killed run, ...)."""

    def __init__(self, nodes: list[str], domain: str | None = None) -> None:
        self.nodes = sorted(nodes)
        self.domain = domain if domain is not None else os.environ.get("ROS_DOMAIN_ID", "")
        where = f"ROS_DOMAIN_ID={self.domain}" if self.domain else "ROS_DOMAIN_ID 0 (unset)"
        super().__init__(
            f"not starting the graph: {where} already has {len(self.nodes)} node(s) it did not "
            f"start: {', '.join(self.nodes)}. Stop their processes (leftovers of an earlier "
            "run?), or start the graph in another ROS_DOMAIN_ID; if they belong with this "
            "graph, skip this check (bringup --allow-other-nodes, Graph(check_domain=False)).")


@dataclass
class NodeProcess:
    name: str
    argv: list[str]
    process: subprocess.Popen | None = None
    log_path: Path | None = None
    expected_exit: bool = False  # actors with max_episodes end by themselves

    def log_tail(self, lines: int = 8) -> str:
        """The last lines of this node's log file ('' without one): why it died."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(text[-lines:])


@dataclass
class Graph:
    config: dict[str, Any]
    log_dir: Path | None = None  # children log to files here; None: inherit the terminal
    nodes: list[NodeProcess] = field(default_factory=list)
    check_domain: bool = True  # start() refuses if other nodes are in the ROS domain

    def __post_init__(self) -> None:
        self.config = normalise(self.config)
        self._tmp = tempfile.TemporaryDirectory(prefix="myoe-bringup-")
        self.nodes = self._plan()

    # --- planning ----------------------------------------------------------------------------

    def _params_file(self, name: str, parameters: dict[str, Any]) -> str:
        path = Path(self._tmp.name) / f"{name.replace('/', '_')}.yaml"
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": parameters}}))
        return str(path)

    def _node(self, name: str, package: str, executable: str, parameters: dict[str, Any],
              namespace: str = "") -> NodeProcess:
        argv = [executable_path(package, executable), "--ros-args",
                "--params-file", self._params_file(name, parameters)]
        if namespace:
            argv += ["-r", f"__ns:={namespace}"]
        return NodeProcess(name, argv)

    def _plan(self) -> list[NodeProcess]:
        c = self.config
        run_dir = Path(c["run_dir"]).resolve()
        agent = c["agent"]
        nodes = [self._node("replay_server", "myoe_agent", "replay_server", {
            "directory": str(run_dir / "replay"), "robot_namespace": "/a0",
            **c["replay_server"]["parameters"]})]
        nodes.append(self._node("learner", "myoe_agent", "learner", {
            "run_dir": str(run_dir / "learner"), "spec_service": "/a0/get_spec", **agent,
            **c["learner"]["parameters"]}))
        robot = c["robot"]
        for i in range(c["num_actors"]):
            ns = f"/a{i}"
            robot_params = dict(robot["parameters"])
            robot_params["seed"] = int(robot_params.get("seed", 0)) + 1000 * i
            if c["num_envs"] > 1:  # the actor learns it from the robot's get_spec
                robot_params["num_envs"] = c["num_envs"]
            nodes.append(self._node(f"a{i}/robot", robot["package"], robot["executable"],
                                    robot_params, ns))
            actor_params = {**agent, **c["actor"]["parameters"]}
            actor_params["seed"] = int(actor_params.get("seed", 0)) + 1000 * i
            actor = self._node(f"a{i}/actor", "myoe_agent", "actor", actor_params, ns)
            actor.expected_exit = bool(actor_params.get("max_episodes", 0))
            nodes.append(actor)
        return nodes

    # --- running -----------------------------------------------------------------------------

    def start(self) -> None:
        """Start every node as its own process. Raises ForeignNodesError, before starting any,
        if the ROS domain has nodes other than this process's own (unless check_domain is
        off). Each node dies with the calling thread (see the module docstring)."""
        if self.check_domain:
            found = foreign_nodes(exclude=local_nodes())
            if found:
                raise ForeignNodesError(found)
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        for node in self.nodes:
            out = None
            if self.log_dir is not None:
                node.log_path = self.log_dir / f"{node.name.replace('/', '_')}.log"
                out = open(node.log_path, "ab")
            # A new session (a Ctrl-C at the terminal reaches the nodes only through stop()),
            # and SIGKILL when the thread calling start() ends.
            node.process = subprocess.Popen(node.argv, env=env, stdout=out,
                                            stderr=subprocess.STDOUT if out else None,
                                            start_new_session=True,
                                            preexec_fn=die_with_parent())
            if out is not None:
                out.close()

    def poll_failure(self) -> NodeProcess | None:
        """The first node that died (or ended when it should not have), if any."""
        for node in self.nodes:
            code = node.process.poll() if node.process else None
            if code is not None and (code != 0 or not node.expected_exit):
                return node
        return None

    def all_expected_done(self) -> bool:
        ending = [n for n in self.nodes if n.expected_exit]
        return bool(ending) and all(n.process.poll() == 0 for n in ending)

    def stop(self, grace_s: float = 30.0) -> dict[str, int]:
        """Stop the robots first and wait for them (a driver's clean stop moves the arm to its
        sleep pose and turns torque off while the rest still runs), then every other node
        (learner last, so actors stop sending first): SIGINT, wait, then SIGTERM, then SIGKILL.
        Returns each node's exit code."""
        robots = [n for n in self.nodes if n.name.endswith("/robot")]
        others = [n for n in self.nodes if n not in robots and n.name != "learner"] + \
            [n for n in self.nodes if n.name == "learner"]
        for group in (robots, others):
            _stop_processes(group, grace_s)
        self._tmp.cleanup()
        return {n.name: n.process.returncode for n in self.nodes if n.process}


def _stop_processes(nodes: list[NodeProcess], grace_s: float) -> None:
    """SIGINT each of `nodes` still running, wait up to `grace_s`, then SIGTERM, then SIGKILL."""
    for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        for node in nodes:
            if node.process and node.process.poll() is None:
                node.process.send_signal(sig)
        end = time.monotonic() + wait
        while time.monotonic() < end and any(
                n.process and n.process.poll() is None for n in nodes):
            time.sleep(0.1)


# Discovery on this host mostly takes well under a second, but when the first announcements
# between two participants miss each other, the next periodic one (every 3 s in Fast DDS) is what
# finds the node: measured 0.05 to 3.02 s over 25 checks, a third of them near 3 s.
DISCOVERY_WAIT_S = 4.0
CHECK_NODE = "myoe_domain_check_"  # + pid: the short-lived node that lists the domain's nodes


def foreign_nodes(wait_s: float = DISCOVERY_WAIT_S, exclude: Iterable[str] = ()) -> list[str]:
    """The fully qualified names of the nodes in this ROS domain (ROS_DOMAIN_ID of the
    environment, discovery on this host, as the graph's nodes have it), as a temporary node of
    a context of its own sees them after `wait_s` seconds of discovery; less `exclude` (each
    name listed hides one node of that name) and less every such check node, this one's and
    those of other processes checking at the same time (they publish nothing: a test polling
    the domain while a bringup starts must not make the bringup refuse). rclpy may be
    initialised in other contexts of this process; they are left alone."""
    import rclpy
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    saved = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    if saved != "LOCALHOST":  # as start() gives the nodes; rcl reads it at init
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    try:
        rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    finally:
        if saved is None:
            os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
        elif saved != "LOCALHOST":
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = saved
    try:
        node = rclpy.create_node(f"{CHECK_NODE}{os.getpid()}", context=context,
                                 enable_rosout=False, start_parameter_services=False)
        try:
            time.sleep(wait_s)  # the graph cache fills in the middleware's threads: no spinning
            names = [_qualified(name, ns) for name, ns in node.get_node_names_and_namespaces()]
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    hidden = Counter(exclude)
    found = []
    for name in names:
        if name.rsplit("/", 1)[-1].startswith(CHECK_NODE):
            continue
        if hidden[name] > 0:
            hidden[name] -= 1
        else:
            found.append(name)
    return sorted(found)


def local_nodes() -> list[str]:
    """The fully qualified names of the rclpy nodes alive in this process, in any context: they
    run alongside the graph on purpose (evaluate's listener, a test's watcher). rclpy keeps no
    list of its nodes, so this looks through the objects the garbage collector tracks."""
    node_module = sys.modules.get("rclpy.node")
    if node_module is None:
        return []
    names = []
    for obj in gc.get_objects():
        if issubclass(type(obj), node_module.Node):  # not isinstance: no proxy's __class__
            try:
                names.append(obj.get_fully_qualified_name())
            except Exception:  # destroyed, or its context is shut down: not in the domain
                continue
    return names


def _qualified(name: str, namespace: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def executable_path(package: str, executable: str) -> str:
    try:
        path = Path(get_package_prefix(package)) / "lib" / package / executable
    except PackageNotFoundError:
        raise GraphConfigError(f"package {package!r} is not installed") from None
    if not path.is_file():
        raise GraphConfigError(f"package {package!r} has no executable {executable!r}")
    return str(path)


def normalise(config: dict[str, Any]) -> dict[str, Any]:
    """Fill defaults and check the sections of a graph description."""
    c = copy.deepcopy(config)
    unknown = set(c) - set(SECTIONS)
    if unknown:
        raise GraphConfigError(f"unknown bringup keys {sorted(unknown)}; valid: {SECTIONS}")
    if "robot" not in c or "parameters" not in c["robot"]:
        raise GraphConfigError("bringup needs robot: {package, executable, parameters}")
    c["robot"].setdefault("package", "myoe_sim_bridge")
    c["robot"].setdefault("executable", "sim_bridge")
    c.setdefault("run_dir", "runs/default")
    c.setdefault("num_actors", 1)
    c.setdefault("agent", {})
    c.setdefault("num_envs", 1)
    for key in ("num_actors", "num_envs"):
        if not isinstance(c[key], int) or isinstance(c[key], bool) or c[key] < 1:
            raise GraphConfigError(f"{key} must be a positive integer, got {c[key]!r}")
    for section in ("actor", "replay_server", "learner"):
        c.setdefault(section, {})
        c[section].setdefault("parameters", {})
    if isinstance(c["agent"].get("config_overrides"), dict):  # a YAML mapping: the JSON text
        c["agent"]["config_overrides"] = json.dumps(c["agent"]["config_overrides"])
    replay = c["replay_server"]["parameters"]
    replay["samples_per_insert"] = replay_train_ratio(c["agent"],
                                                      replay.get("samples_per_insert"))
    return c


def replay_train_ratio(agent: dict[str, Any], given: float | None) -> float:
    """The replay server's samples_per_insert: the agent config's runtime.train_ratio (the one
    train ratio, core.conf.train_ratio), or `given` when it agrees or is 0 (no ratio)."""
    try:
        ratio = AgentChoice.from_mapping(agent).config().runtime.train_ratio
        return graph_replay_ratio(ratio, given)
    except TrainRatioMismatch as err:
        raise GraphConfigError(f"replay_server.parameters: {err}") from None
    except (ValueError, TypeError) as err:
        raise GraphConfigError(f"agent: {err}") from None


def load(path: str | os.PathLike) -> dict[str, Any]:
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise GraphConfigError(f"{path}: expected a mapping at the top level")
    return normalise(data)


def describe(graph: Graph) -> str:
    return "\n".join(f"  {n.name:<16} {' '.join(n.argv[:1])}" for n in graph.nodes)


if __name__ == "__main__":
    sys.exit("use `bringup` (myoe_agent.tools.bringup)")
