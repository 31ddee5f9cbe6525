"""Expert episodes for a task, as the episode files the replay server loads (`demo_paths`).

Where the repository ships demonstrations (bags/<robot>/<task>, rosbag2 MCAP), they are
converted with bag_to_episodes. Otherwise a seeded scripted-expert run is written through the
same episode files, in-process (the simulator and expert of myoe_sim_bridge, no ROS), so the
replay server loads both the same way.
"""

from __future__ import annotations

import os
from pathlib import Path

from myoe_agent.core.data import episode_io, labels
from myoe_lab import real_arm

REPO_BAGS = "bags"


def shipped_bag_dir(robot: str, task: str) -> Path | None:
    """bags/<robot>/<task> of the repository, if it holds a bag."""
    root = Path(os.environ.get("MYOE_ROOT", ".")) / REPO_BAGS / robot / task
    return root if root.is_dir() and any(root.rglob("metadata.yaml")) else None


def prepare_demos(robot: str, task: str, out_dir: str | os.PathLike, count: int = 5,
                  seed: int = 0, max_episode_steps: int = 0, noise_std: float = 0.0,
                  cameras: tuple[str, ...] = (), shaking: float = 0.0) -> Path:
    """Write `count` expert episodes to out_dir (reused if already complete); returns out_dir.
    A driven robot's (myoe_lab.real_arm: sevenbot, px100) come from its arm's expert, shaking
    `shaking` rad, as does the px100_twin's with shaking > 0."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if len(list(out.glob("*.safetensors"))) >= count:
        print(f"[demos] using the {count} expert episodes in {out}", flush=True)
        return out
    if robot == real_arm.SEVENBOT:  # through the driver on its emulator, into a bag
        return real_arm.record_sevenbot_demos(out, count, seed, max_episode_steps, shaking)
    if robot == real_arm.PX100:  # on the twin in this process: the driver's spec and physics
        robot, max_episode_steps = real_arm.TWIN, max_episode_steps or real_arm.EPISODE_STEPS
    # the shipped demos are the noise-free expert; noisy demos (the paper's imperfect
    # demonstrations) are always recorded afresh with the scripted expert
    bags = shipped_bag_dir(robot, task) if noise_std == 0.0 and not shaking else None
    if bags is not None:
        from myoe_agent.bags.errors import BagError
        from myoe_agent.tools.bag_to_episodes import convert_bags

        try:
            written = convert_bags([bags], out, limit=count, cameras=tuple(cameras))
        except BagError as err:  # e.g. the bags lack a camera this run observes
            print(f"[demos] cannot use the shipped demos in {bags}: {err}", flush=True)
            written = []
        if len(written) >= count:
            print(f"[demos] converted {len(written)} shipped demos from {bags}", flush=True)
            return out
    options = real_arm.shaking_options(real_arm.PX100, shaking) if shaking else None
    record_scripted(robot, task, out, count, seed, max_episode_steps, noise_std, cameras,
                    options)
    return out


def record_scripted(robot: str, task: str, out: Path, count: int, seed: int,
                    max_episode_steps: int, noise_std: float, cameras: tuple[str, ...],
                    expert_options: dict | None = None) -> None:
    """`count` seeded episodes of the scripted expert (built with `expert_options`)."""
    from myoe_agent.core.loops.local_runner import expert_episode  # imports torch
    from myoe_sim_bridge.envs.registry import make_env
    from myoe_sim_bridge.experts.registry import make_expert

    env = make_env(robot, task, seed=seed, max_episode_steps=max_episode_steps,
                   cameras=cameras)
    expert = make_expert(robot, task, noise_std=noise_std, seed=seed, **(expert_options or {}))
    try:
        for index in range(count):
            columns = expert_episode(env, expert, seed + index).columns  # the actor's episode
            labelled = labels.label_episode(columns, is_expert=True)
            meta = {"source": f"scripted:{robot}/{task}", "episode_index": index,
                    "robot": robot, "task": task, "is_expert": True, "seed": seed + index,
                    "noise_std": noise_std, "expert_options": expert_options or {},
                    "spec": env.spec.to_dict()}
            episode_io.save_episode(out / f"demo-{index:03d}.safetensors", labelled, meta)
            print(f"[demos] scripted expert episode {index + 1}/{count}: "
                  f"{len(columns['reward']) - 1} steps, success "
                  f"{bool(columns['success'].any())}", flush=True)
    finally:
        env.close()

