"""The evaluation protocol of one cell (task, agent, seed, budget, eval schedule, runner): what
`evaluate` runs, a sweep's grid expands to, and run.json records."""

from __future__ import annotations

import dataclasses

from myoe_agent.core.conf.presets import DEFAULT_RECIPE

RUNNERS = ("graph", "in_process")  # in_process: myoe_lab.in_process_run


@dataclasses.dataclass
class Protocol:
    robot: str = "metaworld"
    task: str = "button-press-v3"
    agent: str = "myoe"
    preset: str = "cpu"
    recipe: str = DEFAULT_RECIPE  # how the agent starts from its demos (presets.RECIPES)
    device: str = "cpu"
    seed: int = 0
    env_steps: int = 0           # training env-step budget (0: none)
    minutes: float = 0.0         # wall-clock budget (0: none)
    episode_steps: int = 150     # episode length
    cameras: tuple[str, ...] = ()
    eval_interval: int = 5       # train episodes between evaluation rounds
    eval_episodes: int = 5       # episodes per round
    last_n: int = 100            # headline: success over the last N eval episodes
    demos: int = 5
    demo_noise: float = 0.0      # std of the noise on the experts' actions (imperfect demos)
    run_dir: str = ""
    config_overrides: str = "{}"  # JSON, given to actor and learner alike
    num_envs: int = 1            # environments the sim bridge steps at once (batched actor)
    runner: str = "graph"        # graph (the ROS nodes) or in_process (their parts, one process)
    # in_process: keep the final learner checkpoint (agent.safetensors) and the replay
    # (replay/) in the run directory, for the regret probe (myoe_lab.regret_probe)
    keep_model: bool = False
    # in_process: an eval round's episodes stepped together on this many envs of their own,
    # one batched policy forward per step (core.loops.eval_round); 0: one after the other on
    # the training env, as the graph's actor does
    eval_envs: int = 0

    def __post_init__(self) -> None:
        if self.env_steps <= 0 and self.minutes <= 0:
            raise ValueError("give a budget: env_steps > 0 and/or minutes > 0")
        if self.eval_interval < 1 or self.eval_episodes < 1:
            raise ValueError("eval_interval and eval_episodes must be at least 1")
        if self.num_envs < 1:
            raise ValueError("num_envs must be at least 1")
        if self.runner not in RUNNERS:
            raise ValueError(f"runner must be one of {', '.join(RUNNERS)}, got {self.runner!r}")
        if self.runner == "in_process" and self.num_envs != 1:
            raise ValueError("the in_process runner steps one environment (num_envs 1)")
        if self.eval_envs < 0 or (self.eval_envs and self.runner != "in_process"):
            raise ValueError("eval_envs (>= 0) is for the in_process runner")
        if self.keep_model and self.runner != "in_process":
            raise ValueError("keep_model is for the in_process runner (a graph run keeps its "
                             "learner checkpoints and replay in its run directory anyway)")
