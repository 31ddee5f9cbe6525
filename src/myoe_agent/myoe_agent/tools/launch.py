"""Starts the learning graph as separate processes (`ros2 launch` is not installable here).

A graph description (the bringup YAML, see config/bringup_*.yaml):

  run_dir: runs/button-press-v3        # learner checkpoints/metrics, replay storage, logs
  num_actors: 1                        # each actor gets its own robot, in namespace /a<i>
  agent: {preset: cpu, agent: myoe}    # given to every actor and the learner alike
  robot: {package: myoe_sim_bridge, executable: sim_bridge, parameters: {...}}
  actor: {parameters: {...}}
  replay_server: {parameters: {...}}
  learner: {parameters: {...}}

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. Stopping sends SIGINT to every
node (so each saves its state), then escalates to SIGTERM and SIGKILL after grace periods.
"""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_prefix

SECTIONS = ("run_dir", "num_actors", "agent", "robot", "actor", "replay_server", "learner")


class GraphConfigError(ValueError):
    """The bringup YAML is incomplete or inconsistent."""


@dataclass
class NodeProcess:
    name: str
    argv: list[str]
    process: subprocess.Popen | None = None
    log_path: Path | None = None
    expected_exit: bool = False  # actors with max_episodes end by themselves


@dataclass
class Graph:
    config: dict[str, Any]
    log_dir: Path | None = None  # children log to files here; None: inherit the terminal
    nodes: list[NodeProcess] = field(default_factory=list)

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
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        for node in self.nodes:
            out = None
            if self.log_dir is not None:
                node.log_path = self.log_dir / f"{node.name.replace('/', '_')}.log"
                out = open(node.log_path, "ab")
            node.process = subprocess.Popen(node.argv, env=env, stdout=out,
                                            stderr=subprocess.STDOUT if out else None,
                                            start_new_session=True)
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
        """SIGINT every node still running (learner last, so actors stop sending first), wait,
        then SIGTERM, then SIGKILL. Returns each node's exit code."""
        order = [n for n in self.nodes if n.name != "learner"] + \
            [n for n in self.nodes if n.name == "learner"]
        for node in order:
            if node.process and node.process.poll() is None:
                node.process.send_signal(signal.SIGINT)
        for sig, wait in ((None, grace_s), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if sig is not None:
                for node in order:
                    if node.process and node.process.poll() is None:
                        node.process.send_signal(sig)
            end = time.monotonic() + wait
            while time.monotonic() < end and any(
                    n.process and n.process.poll() is None for n in order):
                time.sleep(0.1)
        self._tmp.cleanup()
        return {n.name: n.process.returncode for n in self.nodes if n.process}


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
    if not isinstance(c["num_actors"], int) or c["num_actors"] < 1:
        raise GraphConfigError(f"num_actors must be a positive integer, got {c['num_actors']}")
    for section in ("actor", "replay_server", "learner"):
        c.setdefault(section, {})
        c[section].setdefault("parameters", {})
    return c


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
