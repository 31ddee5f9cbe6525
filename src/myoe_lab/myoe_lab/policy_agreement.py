"""One PX100 checkpoint, two robots: the sim bridge serving the physics twin, and the unchanged
px100_driver on the twin's servo bus (issue 31). The same policy should do as well on both.

  ./myoe run myoe_lab policy_agreement docs/results/real-arm/px100/px100-block-picking/myoe/seed0 \
      --episodes 10 --out docs/results/real-arm/agreement.json

Loads the cell's latest learner checkpoint (RUN/learner/checkpoints), starts each robot node as
a process in a namespace of its own (the sim bridge with robot px100_twin and the driver's
episode settings, ending at success; px100_twin_driver with a real-arm cell's parameters, at
1 Hz in real time), and plays `--episodes` deterministic (eval-mode) episodes on each through
the robot's ROS interface (robot_over_ros, the actor's own episode loop). Prints and writes
each robot's successes and returns, and whether the two success rates agree within sampling
noise (Fisher's exact test, two-sided, p > 0.05). The block's places are seeded on both, from
different streams: the comparison is of rates, not of episodes.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from myoe_lab import real_arm

ROBOTS = ("sim_bridge", "driver")
ALPHA = 0.05


def robot_process(name: str, namespace: str, seed: int):
    """The robot node's process (record_demos.ros_process: dies with this one)."""
    from myoe_agent.tools.record_demos import ros_process

    if name == "sim_bridge":
        params = [f"robot:={real_arm.TWIN}", "task:=px100-block-picking", f"seed:={seed}",
                  f"max_episode_steps:={real_arm.EPISODE_STEPS}", "terminate_on_success:=true"]
        return ros_process("myoe_sim_bridge", "sim_bridge", namespace, params)
    node = real_arm.robot_node(real_arm.PX100, "px100-block-picking", seed, 0)
    params = [f"{k}:={str(v).lower() if isinstance(v, bool) else v}"
              for k, v in node["parameters"].items()]
    return ros_process(node["package"], node["executable"], namespace, params)


def play(agent, namespace: str, episodes: int, seed: int) -> list[tuple[bool, float, int]]:
    """(success, return, length) of each eval episode of `agent` on the robot there."""
    from myoe_agent.core.loops.actor_settings import ActorSettings
    from myoe_agent.core.loops.local_runner import LocalRunner
    from myoe_lab.robot_over_ros import RobotOverRos

    env = RobotOverRos(namespace, timeout_s=120.0)
    try:
        runner = LocalRunner(env, agent, ActorSettings(mode="eval", wait_for_weights=False),
                             seed=seed)
        out = []
        for i in range(episodes):
            end = runner.episode().end
            out.append((bool(end.success), float(end.episode_return), int(end.length)))
            print(f"[agreement] {namespace}: episode {i + 1}/{episodes} success {end.success}, "
                  f"return {end.episode_return:.1f}, {end.length} steps", flush=True)
        return out
    finally:
        env.close()


def compare(results: dict[str, list[tuple[bool, float, int]]]) -> dict:
    from scipy.stats import fisher_exact

    wins = {name: sum(ok for ok, _, _ in r) for name, r in results.items()}
    n = {name: len(r) for name, r in results.items()}
    a, b = ROBOTS
    _, p = fisher_exact([[wins[a], n[a] - wins[a]], [wins[b], n[b] - wins[b]]])
    return {"success": {k: wins[k] / n[k] for k in ROBOTS},
            "return": {k: float(np.mean([r for _, r, _ in results[k]])) for k in ROBOTS},
            "episodes": n, "fisher_p": float(p), "agree": bool(p > ALPHA),
            "per_episode": {k: [list(e) for e in results[k]] for k in ROBOTS}}


def main(argv: list[str] | None = None) -> int:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path, help="a PX100 cell's run directory (its "
                        "learner/checkpoints)")
    parser.add_argument("--episodes", type=int, default=10, help="eval episodes on each robot")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the blocks' places")
    parser.add_argument("--out", type=Path, help="write the figures as JSON here")
    args = parser.parse_args(argv)

    from myoe_agent.core.data import checkpoint as ckpt
    from myoe_agent.core.data.checkpoint_dir import CheckpointDir
    from myoe_agent.core.runtime.agent import Agent
    from myoe_agent.tools.record_demos import stop
    from myoe_robot_interface.ros_domain import claim_domain_id
    from myoe_robot_interface.spec import RobotSpec

    path = CheckpointDir(args.run_dir / "learner" / "checkpoints").latest()
    if path is None:
        parser.error(f"no learner checkpoint in {args.run_dir}")
    claim_domain_id()
    spec = RobotSpec.from_dict(ckpt.read(path)[1]["spec"])  # the robot it learned on
    results = {}
    for name in ROBOTS:
        agent = Agent.load_checkpoint(path, spec)  # a fresh one each: same start on both
        namespace = f"/agreement_{os.getpid()}_{name}"
        proc = robot_process(name, namespace, args.seed)
        try:
            results[name] = play(agent, namespace, args.episodes, args.seed)
        finally:
            stop(proc, name)
    figures = {"checkpoint": str(path), "update": int(agent.step), **compare(results)}
    print(f"[agreement] success: sim bridge {figures['success']['sim_bridge']:.2f}, driver "
          f"{figures['success']['driver']:.2f} over {args.episodes} episodes each; Fisher p = "
          f"{figures['fisher_p']:.2f}: {'agree' if figures['agree'] else 'DIFFER'} within "
          "sampling noise", flush=True)
    if args.out:
        args.out.write_text(json.dumps(figures, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
