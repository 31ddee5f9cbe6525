"""The evaluation protocol of one cell (task, agent, seed, budget, eval schedule, runner): what
`evaluate` runs, a sweep's grid expands to, and run.json records."""

from __future__ import annotations

import dataclasses
import math

from myoe_agent.core.conf.presets import AGENTS, DEFAULT_RECIPE, PRESETS
from myoe_agent.core.loops.eval_schedule import EvalSchedule
from myoe_robot_interface.settings import setting

RUNNERS = ("graph", "in_process")  # in_process: myoe_lab.in_process_run
EVAL_SCHEDULES = ("every", "ends")  # core.loops.eval_schedule
SPARSE_FACTOR = 5  # ends: eval_interval x this between the dense rounds
DRIVEN_ROBOTS = ("sevenbot", "px100")  # robots behind a driver node (myoe_lab.real_arm)
SHAKING_ROBOTS = (*DRIVEN_ROBOTS, "px100_twin")  # whose scripted experts shake (demo_shaking)


@dataclasses.dataclass
class Protocol:
    """One cell's protocol; each field is also an option of `evaluate` and the main job
    (`--env-steps` for env_steps), its doc the option's help."""

    robot: str = setting("metaworld", "simulator: metaworld, robosuite, kitchen, pointmass or "
                         "px100_twin (the sim bridge); or a driver on an emulated arm, graph "
                         "runner only: sevenbot (task reach) or px100 (the PX100 driver on the "
                         "physics twin's bus, task px100-block-picking; myoe_lab.real_arm)")
    task: str = setting("button-press-v3", "the simulator's task, e.g. Meta-World "
                        "handle-pull-v3 or button-press-v3")
    agent: str = setting("myoe", "algorithm: " + ", ".join(AGENTS))
    preset: str = setting("cpu", "agent size: " + ", ".join(PRESETS) + " (cpu: state "
                          "observations, minutes on 2 cores; paper_12m: the paper's pixel "
                          "model, a GPU job)")
    recipe: str = setting(DEFAULT_RECIPE, "how the agent starts from its demos: selfimit "
                          "(bootstrap, and it also clones its own successful episodes), "
                          "bootstrap (pretraining, demos in every batch) or paper")
    device: str = setting("cpu", "torch device of the agent: cpu or cuda")
    seed: int = setting(0, "seed of the simulator, the demos and the agent")
    env_steps: int = setting(0, "budget: training env steps (actions) before the job stops "
                             "(0: no step budget)")
    minutes: float = setting(0.0, "budget: wall-clock minutes of learning, demo preparation "
                             "not counted (0: no time budget; the first budget spent stops it)")
    episodes: int = setting(0, "budget: training episodes before the job stops (0: no episode "
                            "budget; the paper's real-arm cells: 125)")
    episode_steps: int = setting(150, "actions per episode, training and evaluation")
    cameras: tuple[str, ...] = setting((), "camera names to observe, e.g. corner (none: state "
                                       "observations only, no rendering)", items=str)
    eval_interval: int = setting(5, "training episodes between evaluation rounds (0: none, "
                                 "and the headline reads the training episodes, as the paper's "
                                 "real-arm table does)")
    eval_episodes: int = setting(5, "deterministic (non-learning) episodes per evaluation "
                                 "round")
    eval_schedule: str = setting("every", "every: a round after every eval_interval training "
                                 "episodes; ends: that only for the rounds the headline reads "
                                 "(the first and the last last_n evaluation episodes, from the "
                                 "same rounds as with every) and every "
                                 f"{SPARSE_FACTOR} x eval_interval in between, evaluating far "
                                 "fewer steps than it trains (needs env_steps)")
    last_n: int = setting(100, "headline: the success rate over the last N evaluation "
                          "episodes (printed beside that of the first N)")
    demos: int = setting(5, "expert demonstrations to learn from (the shipped demo bags where "
                         "there are enough, else recorded with the scripted expert)")
    demo_noise: float = setting(0.0, "std of Gaussian noise on the scripted expert's actions "
                                "(actions lie in [-1, 1]; > 0: imperfect demos, recorded "
                                "afresh)")
    demo_shaking: float = setting(0.0, "sevenbot, px100 and px100_twin: amplitude (rad) of "
                                  "the arm's shaking in the scripted expert's demos, the paper's "
                                  "\"cascading errors\" (0: none)")
    run_dir: str = setting("", "directory for results.csv, run.json, the logs and the nodes' "
                           "state (empty: runs/TASK-AGENT-seedSEED-DATE-TIME)")
    config_overrides: str = setting("{}", "JSON object of agent config overrides, given to "
                                    "actor and learner alike, e.g. "
                                    "'{\"runtime.pretrain_updates\": 300}'")
    num_envs: int = setting(1, "environments the sim bridge steps at once, the actor acting on "
                            "all of them in one forward pass (batched actor)")
    runner: str = setting("graph", "graph: the ROS nodes as separate processes, as on a robot; "
                          "in_process: their parts in one process, without ROS")
    keep_model: bool = setting(False, "in_process only: keep the final learner checkpoint "
                               "(agent.safetensors) and the replay (replay/) in the run "
                               "directory, for the regret probe (myoe_lab.regret_probe)")
    eval_envs: int = setting(0, "in_process only: play an evaluation round's episodes together "
                             "on this many envs of their own, one batched policy step for all "
                             "(0: one after the other on the training env, as the graph's "
                             "actor does)")

    def __post_init__(self) -> None:
        if self.env_steps <= 0 and self.minutes <= 0 and self.episodes <= 0:
            raise ValueError("give a budget: env_steps > 0, episodes > 0 and/or minutes > 0")
        if self.eval_interval < 0 or self.eval_episodes < 1 or self.episodes < 0:
            raise ValueError("eval_interval and episodes must not be negative, eval_episodes "
                             "must be at least 1")
        if self.eval_interval == 0 and self.eval_schedule != "every":
            raise ValueError("eval_schedule ends needs evaluation rounds (eval_interval > 0)")
        if self.eval_schedule not in EVAL_SCHEDULES:
            raise ValueError(f"eval_schedule must be one of {', '.join(EVAL_SCHEDULES)}, got "
                             f"{self.eval_schedule!r}")
        if self.eval_schedule == "ends" and self.env_steps <= 0 and self.episodes <= 0:
            raise ValueError("eval_schedule ends needs an env-step or episode budget: the "
                             "run's last rounds are placed from it")
        if self.num_envs < 1:
            raise ValueError("num_envs must be at least 1")
        if self.runner not in RUNNERS:
            raise ValueError(f"runner must be one of {', '.join(RUNNERS)}, got {self.runner!r}")
        if self.robot in DRIVEN_ROBOTS and (self.runner != "graph" or self.num_envs != 1
                                             or self.cameras):
            raise ValueError(f"robot {self.robot} is one emulated arm behind its driver node: "
                             "the graph runner only, num_envs 1, no cameras")
        if self.demo_shaking < 0 or (self.demo_shaking and self.robot not in SHAKING_ROBOTS):
            raise ValueError(f"demo_shaking (>= 0) is for {', '.join(SHAKING_ROBOTS)}")
        if self.runner == "in_process" and self.num_envs != 1:
            raise ValueError("the in_process runner steps one environment (num_envs 1)")
        if self.eval_envs < 0 or (self.eval_envs and self.runner != "in_process"):
            raise ValueError("eval_envs (>= 0) is for the in_process runner")
        if self.keep_model and self.runner != "in_process":
            raise ValueError("keep_model is for the in_process runner (a graph run keeps its "
                             "learner checkpoints and replay in its run directory anyway)")

    @property
    def train_episodes(self) -> int:
        """Training episodes of the budget (the episode budget, else the env-step budget's
        whole episodes; 0 without either)."""
        if self.episodes > 0:
            return self.episodes
        return math.ceil(self.env_steps / self.episode_steps) if self.env_steps > 0 else 0

    @property
    def headline_mode(self) -> str:
        """The episodes the headline reads: eval ones, or the training ones without rounds."""
        return "eval" if self.eval_interval > 0 else "train"

    def schedule(self) -> EvalSchedule:
        """The actor's evaluation schedule for this protocol."""
        if self.eval_schedule == "every":
            return EvalSchedule(self.eval_interval)
        return EvalSchedule.with_dense_ends(self.eval_interval, self.eval_episodes, self.last_n,
                                            self.train_episodes, SPARSE_FACTOR)

    def actor_eval_settings(self) -> dict[str, int]:
        """The ActorSettings (ROS parameters) of this protocol's evaluation schedule."""
        schedule = self.schedule()
        return {"eval_interval": schedule.interval, "eval_episodes": self.eval_episodes,
                "eval_sparse_interval": schedule.sparse_interval,
                "eval_dense_first": schedule.dense_first,
                "eval_dense_from": schedule.dense_from}
