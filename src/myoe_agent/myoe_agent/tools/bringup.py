"""bringup: start the whole learning graph for a task and preset from a YAML.

  ros2 run myoe_agent bringup --config <share>/config/bringup_button_press.yaml
  ./myoe run myoe_agent bringup --config src/myoe_agent/config/bringup_button_press.yaml \
      --set num_actors=2 --set agent.preset=tiny

Starts the replay server, the learner, and per actor a robot node and an actor node, each as
its own process. Ctrl-C (or SIGTERM) is forwarded as SIGINT to every node so each saves its
state; bringup exits non-zero if any node dies (an actor whose robot cannot reset, too),
and prints the end of that node's log. The nodes die with bringup (also when it is
killed), and bringup refuses to start (exit 2, naming them) when its ROS domain already has
nodes it did not start, unless --allow-other-nodes.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import get_package_share_directory

from myoe_agent.tools import launch


def apply_set(config: dict[str, Any], assignment: str) -> None:
    """`a.b.c=value` (value parsed as YAML) into the nested config."""
    if "=" not in assignment:
        raise launch.GraphConfigError(f"--set needs key=value, got {assignment!r}")
    key, value = assignment.split("=", 1)
    *path, last = key.split(".")
    node = config
    for part in path:
        node = node.setdefault(part, {})
    node[last] = yaml.safe_load(value)


def resolve_config(name: str) -> Path:
    """A path, or the name of a YAML in myoe_agent's share/config."""
    path = Path(name)
    if path.exists():
        return path
    shared = Path(get_package_share_directory("myoe_agent")) / "config" / name
    for candidate in (shared, shared.with_suffix(".yaml")):
        if candidate.exists():
            return candidate
    raise launch.GraphConfigError(f"no bringup config {name!r} (a path, or a file in "
                                  f"{shared.parent})")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", default="bringup_button_press.yaml",
                        help="bringup YAML (path or name in myoe_agent/config)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a key of the YAML, e.g. agent.preset=tiny")
    parser.add_argument("--num-envs", type=int, help="environments each sim bridge steps at "
                        "once, acted on in one batch (the YAML's num_envs; default 1)")
    parser.add_argument("--log-dir", help="write each node's output to a file here")
    parser.add_argument("--allow-other-nodes", action="store_true",
                        help="start even if the ROS domain has nodes this bringup did not start "
                        "(by default it refuses and names them)")
    args = parser.parse_args(argv)
    try:
        config = yaml.safe_load(resolve_config(args.config).read_text())
        for assignment in args.set:
            apply_set(config, assignment)
        if args.num_envs is not None:
            config["num_envs"] = args.num_envs
        graph = launch.Graph(config, Path(args.log_dir) if args.log_dir else None,
                             check_domain=not args.allow_other_nodes)
    except launch.GraphConfigError as err:
        print(f"bringup: {err}", file=sys.stderr)
        return 2
    print(f"bringup: starting {len(graph.nodes)} nodes\n{launch.describe(graph)}", flush=True)

    stopping = {"signal": None}

    def on_signal(signum, _frame):
        stopping["signal"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        graph.start()
    except launch.ForeignNodesError as err:
        print(f"bringup: {err}", file=sys.stderr)
        graph.stop()  # nothing runs yet: removes the parameter files
        return 2
    dead = None
    while stopping["signal"] is None:
        dead = graph.poll_failure()
        if dead is not None or graph.all_expected_done():
            break
        time.sleep(0.2)
    if dead is not None:
        tail = dead.log_tail()
        print(f"bringup: node {dead.name} exited with code {dead.process.returncode}; "
              "stopping the graph" + (f"; the end of {dead.log_path}:\n{tail}" if tail else ""),
              file=sys.stderr, flush=True)
    codes = graph.stop()
    failed = {k: v for k, v in codes.items() if v not in (0, -signal.SIGINT)}
    print(f"bringup: stopped; exit codes {codes}", flush=True)
    return 1 if dead is not None or failed else 0


if __name__ == "__main__":
    sys.exit(main())
