"""The evaluation protocol in one process: the cell `evaluate` runs, without the ROS graph.

  ./myoe run myoe_lab evaluate --runner in_process --task handle-pull-v3 --env-steps 100000 \
      --run-dir runs/handle-pull-in-process

The same parts as the graph, called instead of messaged: the same demos (prepare_demos: the
shipped bags or the seeded scripted expert), the replay server's store and sampler
(ReplayService, loading those demos as the node does), the learner's loop (LearnerLoop:
pretraining on demo-only batches, then updates on main and positive batches), the agent built as
the nodes build it (make_agent), the actor's own loop (core.loops.local_runner over the ActorLoop:
its episode buffer, drawn actions and eval schedule, a round of `eval_episodes` deterministic
episodes after every `eval_interval` training episodes, on the training env; with `eval_envs`,
a round's episodes side by side on envs of their own, one batched forward per step,
core.loops.eval_round), and
the same results.csv and run.json (with learner_metrics.csv). What differs: acting and learning
take turns in one thread, so the updates per training env step are the config's train ratio
exactly (the graph's rate limiter keeps it within a tolerance) and every episode acts with the
weights of the latest update (the graph's actor with the last published ones, every 20
updates). No DDS and no node processes: on 2 cores a cell costs about a quarter of the graph's
time, which is what makes the 100,000-step table affordable (docs/results.md says which rows
ran which way).
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import shutil
import signal
import tempfile
import time
import types
from collections.abc import Iterator
from pathlib import Path

from myoe_lab.expert_demos import prepare_demos

ACTOR = "in_process"
MODEL_FILE = "agent.safetensors"  # the final learner checkpoint, with keep_model
METRICS_EVERY = 10  # training episodes between rows of learner_metrics.csv


def eval_env_seed(seed: int, i: int) -> int:
    """The seed of eval env i (eval_envs): streams of their own, apart from the training env's
    and the demos' (seed + 0..demos-1)."""
    return seed + 10_000 * (i + 1)


def episode_msg(end, version: int) -> types.SimpleNamespace:
    """What the actor would publish on episode_result for this episode (an EpisodeResult's
    fields) from its core.loops.actor_loop.EpisodeEnd; in one process the policy version is the
    update count."""
    return types.SimpleNamespace(**{**dataclasses.asdict(end), "actor": ACTOR,
                                    "policy_version": version})


def run(p) -> tuple[Path, dict]:
    """Run the protocol `p` (protocol.Protocol) here; the run directory and run.json's summary."""
    from myoe_agent.core.loops import in_process as tl
    from myoe_agent.core.loops.actor_loop import ActorSettings
    from myoe_agent.core.loops.eval_round import EvalRound
    from myoe_agent.core.loops.local_runner import LocalRunner
    from myoe_agent.core.runtime.agent_choice import AgentChoice, make_agent
    from myoe_agent.core.runtime.metrics_log import MetricsLog
    from myoe_lab.run_facts import PhaseClock, RunningCells, TimedActing, TimedEnv, machine_facts
    from myoe_lab.run_record import Progress, interrupt_on_signals, write_results
    from myoe_sim_bridge.envs.registry import make_env

    run_dir = Path(p.run_dir or f"runs/{p.task}-{p.agent}-seed{p.seed}-in-process-"
                   f"{time.strftime('%Y%m%d-%H%M%S')}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    print(f"[eval] {p.agent}/{p.preset} ({p.recipe}) on {p.robot} {p.task}, seed {p.seed}, in "
          f"one process; run directory {run_dir}", flush=True)
    demo_dir = prepare_demos(p.robot, p.task, run_dir / "demos", count=p.demos, seed=p.seed,
                             max_episode_steps=p.episode_steps, noise_std=p.demo_noise,
                             cameras=p.cameras, shaking=p.demo_shaking)
    options = {"seed": p.seed, "max_episode_steps": p.episode_steps}
    if p.cameras:
        options["cameras"] = list(p.cameras)
    env = make_env(p.robot, p.task, **options)
    agent = make_agent(AgentChoice(p.preset, p.agent, p.recipe, p.device, p.seed,
                                   p.config_overrides,
                                   int(os.environ.get("OMP_NUM_THREADS", "1"))), env.spec)
    progress = Progress(p)
    interrupted = False
    clock = PhaseClock()  # where the time goes: run.json's phases
    with replay_directory(run_dir, p.keep_model) as directory, RunningCells() as cells:
        replay = tl.in_process_replay(env.spec, directory, p.seed, (str(demo_dir),))
        learner = tl.in_process_learner(agent, replay)
        learner.batches.sample = clock.timed("replay_s", learner.batches.sample)
        progress.on_round = cells.sample
        metrics = MetricsLog(run_dir, name="learner_metrics", tensorboard=False)
        # the actor's loop, its eval schedule included; the policy and the simulator timed
        # apart in training episodes, a whole evaluation episode as eval_s
        runner = LocalRunner(TimedEnv(env, clock), TimedActing(agent, clock), ActorSettings(
            **p.actor_eval_settings(), wait_for_weights=False), seed=p.seed, on_chunk=clock.timed(
                "replay_s", tl.replay_sink(replay, "train")))

        eval_round = EvalRound(runner, [make_env(p.robot, p.task, **dict(
            options, seed=eval_env_seed(p.seed, i))) for i in range(p.eval_envs)]
                               ) if p.eval_envs else None

        def one():
            """One episode in the schedule's mode (a whole round with eval_envs): counted,
            reported, (train) paid for."""
            mode = runner.next_mode
            if mode == "eval" and eval_round is not None:
                with clock.phase("eval_s"):
                    ends = [f.end for f in eval_round.run()]
                for end in ends:
                    progress.on_result(episode_msg(end, agent.step))
                return ends[-1]
            with clock.phase("eval_s") if mode == "eval" else contextlib.nullcontext():
                end = runner.episode().end
            if mode == "train":
                learner.owe(end.length)
            progress.on_result(episode_msg(end, agent.step))
            return end

        def train_owed() -> None:
            with clock.phase("update_s"):
                learner.train_owed()

        previous = interrupt_on_signals()  # SIGTERM too: the results are still written
        try:
            if learner.pretraining_left():
                with clock.phase("pretrain_s"):
                    learner.pretrain_phase()
            # the first reset with the run's seed, then the env's own stream; an eval round
            # after every eval_interval training episodes sees the updates they paid for
            while not progress.budget_spent() or runner.next_mode == "eval":
                train_owed()
                end = one()
                if end.mode == "train" and end.train_episodes % METRICS_EVERY == 0 \
                        and learner.last_metrics:
                    metrics.write(agent.step, {**learner.last_metrics,
                                               "train_env_steps": progress.train_steps})
        except KeyboardInterrupt:
            interrupted = True
            print("[eval] interrupted; writing what ran", flush=True)
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)
            metrics.close()
            for e in [env, *(eval_round.envs if eval_round else [])]:
                e.close()
            if p.keep_model:  # with replay/, what the regret probe reads
                agent.save_checkpoint(run_dir / MODEL_FILE)
    online = agent.step - learner.counters["pretrain_updates"]
    summary = write_results(p, run_dir, progress, None, {}, interrupted, extra={
        "runner": ACTOR, "updates": int(agent.step),
        "pretrain_updates": int(learner.counters["pretrain_updates"]),
        "updates_per_env_step": round(online / max(progress.train_steps, 1), 5),
        "configured_updates_per_env_step": round(1.0 / learner.env_steps_per_update, 5),
        "phases": clock.summary(),
        **machine_facts(agent.autocast, torch_threads(), cells.peak)})
    return run_dir, summary


@contextlib.contextmanager
def replay_directory(run_dir: Path, keep: bool) -> Iterator[str]:
    """The replay's directory: run_dir/replay, emptied first, when the run keeps its model;
    else a temporary one."""
    if not keep:
        with tempfile.TemporaryDirectory(prefix="myoe-replay-") as directory:
            yield directory
        return
    directory = run_dir / "replay"
    shutil.rmtree(directory, ignore_errors=True)
    directory.mkdir(parents=True)
    yield str(directory)


def torch_threads() -> int:
    import torch
    return torch.get_num_threads()
