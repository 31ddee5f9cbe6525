"""What a learner does, without ROS: sample, train, publish, checkpoint, log, resume.

The learner node (nodes/learner.py) and the in-process runners (core/loops/in_process.py) both
run one LearnerLoop. What differs is injected: `sample` (core.runtime.update_batches.Sample: the
node's replay/sample client, or core.runtime.update_batches.service_sample over a ReplayService in
this process), `publish` (the weights sink: the node's policy_weights publisher; None in process,
where the acting agent is the trained one) and `replay_stats` (the replay's counters).

A run (`run()`, the node's training thread): while `pretraining_left()`, the demo bootstrap's
pretraining on demo-only batches (the replay's "expert" table), then the first weights; then
online updates on main batches (with demo sequences) and positive batches, weights every
`publish_every` updates, a checkpoint every `checkpoint_every_s`, a progress line and a
metrics row every `log_every_s`, until stopped or `max_updates`; then a last checkpoint and
weights. The batches of the next `prefetch_depth` updates are sampled in a thread of their own
(core.runtime.prefetch). The in-process loop keeps its own cadence instead: `owe(env_steps)` adds
what the config's train ratio owes for new env steps and `train_owed()` does those updates now.

A learner resumes from the latest checkpoint of its run directory (`open_agent`) with the
update count it had, and refuses a checkpoint of another config. Its weights versions go on
from the last one the run published (core.runtime.weights_version), so they never go back.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from myoe_agent.core.conf.train_ratio import TrainRatioMismatch, replay_ratio_problem
from myoe_agent.core.data.checkpoint_dir import CheckpointDir
from myoe_agent.core.runtime import weights_codec
from myoe_agent.core.runtime.demo_mix import demo_rows
from myoe_agent.core.runtime.keep_freed_memory import keep_freed_memory
from myoe_agent.core.runtime.metrics_log import MetricsLog, RateMeter, format_duration
from myoe_agent.core.runtime.prefetch import Prefetcher
from myoe_agent.core.runtime.update_batches import NoDemos, ReplayBatches, Sample, UpdateBatches
from myoe_agent.core.runtime.weights_version import WeightsVersion
from myoe_robot_interface.settings import setting

COUNTER_KEYS = ("updates", "skipped_updates", "not_ready", "pretrain_updates", "demo_sequences",
                "batch_wait_s", "train_s")


@dataclasses.dataclass(frozen=True)
class LearnerSettings:
    """The learner's settings: the learner node declares each as a ROS parameter."""

    run_dir: str = setting("runs/default", "checkpoints, metrics.csv and TensorBoard logs go "
                           "here")
    publish_every: int = setting(20, "publish weights every this many updates")
    checkpoint_every_s: float = setting(300.0, "seconds between periodic checkpoints")
    keep_checkpoints: int = setting(2, "checkpoints kept")
    max_updates: int = setting(0, "stop after this many updates (0: until shut down); sets the "
                               "ETA")
    use_positive_table: bool = setting(True, "one update on a batch of the positive table per "
                                       "step (reference)")
    prefetch_depth: int = setting(2, "updates whose batches are sampled while one trains (0: "
                                  "sampled between updates); each prefetched main batch counts "
                                  "against the replay's train ratio when sampled")
    log_every_s: float = setting(10.0, "seconds between progress lines and metric rows")
    tensorboard: bool = setting(True, "write TensorBoard logs")
    # the node's alone: where the robot's spec and the replay are
    spec_file: str = setting("", "RobotSpec JSON instead of asking the robot's get_spec")
    spec_service: str = setting("get_spec", "robot get_spec srv")
    replay_namespace: str = setting("/replay", "replay server services")

    def __post_init__(self) -> None:
        if self.prefetch_depth < 0:
            raise ValueError(f"prefetch_depth must be >= 0, got {self.prefetch_depth}")


@dataclasses.dataclass(frozen=True)
class WeightsOut:
    """One publication of acting weights (a PolicyWeights message)."""

    version: int
    learner_step: int
    config_hash: str
    checksum: str
    payload: bytes


class ResumeError(Exception):
    """The run directory's checkpoint cannot be resumed by this learner."""


def open_agent(fresh: Any, run_dir: str | Path, keep: int, spec: Any, device: str,
               log: Any) -> Any:
    """The agent of the latest checkpoint in run_dir (its update count with it), or `fresh` in a
    new run; ResumeError when the checkpoint is unreadable or of another config."""
    latest = CheckpointDir(Path(run_dir) / "checkpoints", keep).latest()
    if latest is None:
        log.info(f"new run in {run_dir}")
        return fresh
    try:
        agent = type(fresh).load_checkpoint(latest, spec, device=device)
    except ValueError as err:
        raise ResumeError(f"cannot resume from {latest}: {err}") from None
    if agent.config_hash != fresh.config_hash:
        raise ResumeError(f"the checkpoint {latest} was made with another config "
                          f"({agent.config_hash[:12]}) than this learner's "
                          f"({fresh.config_hash[:12]}); use another run_dir or the same preset")
    log.info(f"resumed from {latest} at update {agent.step}")
    return agent


class LearnerLoop:
    """One learner's training; see the module docstring."""

    def __init__(self, agent: Any, settings: LearnerSettings, sample: Sample,
                 publish: Callable[[WeightsOut], None] | None, log: Any, *,
                 replay_stats: Callable[[], dict[str, float]] | None = None,
                 shut_down: Callable[[], bool] = lambda: False,
                 pretrain_updates: int | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.agent, self.settings, self.sample, self.sink, self.log = \
            agent, settings, sample, publish, log
        # before the training and prefetch threads start: they then share the main arena
        keep_freed_memory()
        # None: no replay to ask (then the train ratio is not checked, check_train_ratio)
        self.replay_stats = replay_stats or dict
        self._check_ratio = replay_stats is not None
        self.shut_down, self.clock = shut_down, clock
        runtime = agent.config.runtime
        self.pretrain_updates = runtime.pretrain_updates if pretrain_updates is None \
            else pretrain_updates
        self.counters: dict[str, float] = dict.fromkeys(COUNTER_KEYS, 0)
        self.counters["batch_wait_s"] = self.counters["train_s"] = 0.0
        # of the last weights published; a resumed run goes on from its run directory's count
        self.versions = WeightsVersion(settings.run_dir or None)
        self.failed: str | None = None
        self.last_metrics: dict[str, float] = {}
        self.stop_event = threading.Event()
        self.batches = ReplayBatches(
            sample, agent.batch_size, demo_rows(agent.batch_size, runtime.demo_fraction),
            settings.use_positive_table,
            lambda why: log.warning(f"no demo sequences in main batches: {why}"))
        self.on_disk = bool(settings.run_dir)  # "" (in process): no checkpoints, no metrics
        self.checkpoints = CheckpointDir(Path(settings.run_dir) / "checkpoints",
                                         settings.keep_checkpoints) if self.on_disk else None
        self.metrics: MetricsLog | None = None
        self._owed = 0.0

    def start(self) -> None:
        """Say what trains, open the metrics log, publish the first weights unless they come
        after pretraining."""
        counts = self.agent.parameter_counts()
        self.log.info("parameters: " + ", ".join(f"{k} {v:,}" for k, v in counts.items()))
        self.log.info(f"precision: {self.agent.autocast_reason}")
        if self.on_disk:
            self.metrics = MetricsLog(self.settings.run_dir, tensorboard=self.settings.tensorboard)
        if not self.pretraining_left():
            self.publish()

    def pretraining_left(self) -> int:
        """Pretraining updates still to do (a run resumed in the middle of them goes on)."""
        return max(self.pretrain_updates - self.agent.step, 0)

    def stopping(self) -> bool:
        """Told to stop, or shut down (Ctrl-C reaches the context before the loop)."""
        return self.stop_event.is_set() or self.shut_down()

    @property
    def version(self) -> int:
        """Of the last weights published (0: none yet in this run directory)."""
        return self.versions.value

    def stats(self) -> dict[str, float]:
        return dict(self.counters, weights_version=self.version)

    @staticmethod
    def idle_stats() -> dict[str, float]:
        """What stats() says before a loop exists (a learner still setting up)."""
        return dict(dict.fromkeys(COUNTER_KEYS, 0.0), weights_version=0)

    # --- a run ------------------------------------------------------------------------------

    def run(self) -> None:
        """Pretraining left, online training, then the last checkpoint and weights. An error
        sets `failed` and is raised, unless it came from the shutdown (then it is logged and
        the run ends as a stop does)."""
        try:
            self.check_train_ratio()
        except TrainRatioMismatch as err:
            self.failed = f"the learner refuses to train: {err}"
            raise
        try:
            if self.pretraining_left():
                self.pretrain_phase()
            self.online_phase()
        except Exception as err:  # noqa: BLE001 - a dead training thread must be loud
            if not self.shut_down():
                self.failed = f"training stopped: {type(err).__name__}: {err}"
                raise
            # Ctrl-C: rclpy's signal handler shuts the context down before the node is told to
            # stop, and the next publish or service call of this thread raises. A shutdown,
            # not a failure: fall through to the final checkpoint.
            self.log.info(f"training ended by the shutdown at update {self.agent.step} "
                          f"({type(err).__name__})")
        finally:
            if self.failed is None:
                self.save_checkpoint()
                if not self.shut_down():
                    self.publish()

    def check_train_ratio(self, say_after_s: float = 10.0) -> None:
        """Wait for the replay's stats and raise TrainRatioMismatch when its samples_per_insert
        is not this config's runtime.train_ratio (core.conf.train_ratio); 0 (no ratio) is said."""
        if not self._check_ratio:
            return
        start, said = self.clock(), False
        while not self.stopping():
            stats = self.replay_stats()
            if "samples_per_insert" in stats:
                break
            if not said and self.clock() - start >= say_after_s:
                self.log.info("waiting for the replay server's stats (its train ratio)")
                said = True
            self.stop_event.wait(0.1)
        else:
            return
        ratio, replay = self.agent.config.runtime.train_ratio, stats["samples_per_insert"]
        problem = replay_ratio_problem(ratio, replay)
        if problem is not None:
            raise TrainRatioMismatch(problem)
        if replay == 0:
            self.log.warning(f"the replay server has no train ratio (samples_per_insert 0): "
                             f"this learner trains as fast as batches come, not at its "
                             f"runtime.train_ratio {ratio:g}")

    def pretrain_phase(self) -> None:
        """The demo bootstrap's first phase: updates on demo-only batches, then the first
        weights. Without demos in the replay it says so and goes on to online training."""
        total, rate, last_log = self.pretrain_updates, RateMeter(), self.clock()
        rate.update(self.agent.step, last_log)
        log = MetricsLog(self.settings.run_dir, name="pretrain", tensorboard=False) \
            if self.on_disk else None  # columns of its own
        self.log.info(f"pretraining on the demonstrations: {self.pretraining_left()} of {total} "
                      f"updates before the first weights")
        try:
            with self._prefetcher(self.batches.demos, "pretrain") as batches:
                while self.pretraining_left() and not self.stopping():
                    demos = self._next(batches)
                    if demos is None:
                        continue
                    metrics = self.pretrain_update(demos)
                    now = self.clock()
                    if now - last_log >= self.settings.log_every_s:
                        self._pretrain_progress(metrics, rate.update(self.agent.step, now), log)
                        last_log = now
        except NoDemos as why:
            self.log.warning(f"pretraining skipped: {why}")
        finally:
            if log is not None:
                log.close()
        if not self.stopping():
            self.log.info(f"pretraining done at update {self.agent.step}; publishing the first "
                          f"weights")
            self.publish()

    def _pretrain_progress(self, metrics: dict, per_s: float, log: MetricsLog | None) -> None:
        eta = format_duration(self.pretraining_left() / per_s) if per_s > 0 else "?"
        self.log.info(f"pretrain {self.agent.step}/{self.pretrain_updates} | {per_s:.2f} upd/s "
                      f"| expert {metrics.get('loss/expert', float('nan')):.3g} | ETA {eta}")
        if log is not None:
            log.write(self.agent.step, {**metrics, "updates_per_s": per_s})

    def online_phase(self) -> None:
        """Online updates until stopped or max_updates, with the periodic weights, checkpoints,
        progress lines and metric rows."""
        rate, last_log, first = RateMeter(), self.clock(), True
        last_ckpt, waited = last_log, self.counters["batch_wait_s"]
        with self._prefetcher(self.batches.update, "online") as prefetch:
            while not self.stopping():
                if self.settings.max_updates and self.agent.step >= self.settings.max_updates:
                    break
                batches = self._next(prefetch)
                if batches is None:
                    if (now := self.clock()) - last_log >= self.settings.log_every_s:
                        self.log.info(f"waiting for the replay before update {self.agent.step}:"
                                      f" {self.batches.waiting or 'no batch yet'}")
                        last_log = now  # (say why, with its counts)
                    continue
                if first:
                    self.log.info(f"online updates start at update {self.agent.step}")
                    first = False
                metrics = self.update(batches)
                now = self.clock()
                if now - last_ckpt >= self.settings.checkpoint_every_s:
                    self.save_checkpoint()
                    last_ckpt = now
                if now - last_log >= self.settings.log_every_s:
                    wait = (self.counters["batch_wait_s"] - waited) / (now - last_log)
                    self.log_progress(metrics, rate.update(self.agent.step, now), wait)
                    last_log, waited = now, self.counters["batch_wait_s"]

    def _prefetcher(self, fetch, phase: str) -> Prefetcher:
        """Batches fetched ahead by `fetch` (ReplayBatches.demos or .update) for one phase."""
        return Prefetcher(fetch, self.settings.prefetch_depth, name=f"prefetch-{phase}")

    def _next(self, prefetch: Prefetcher):
        """prefetch.get(), counting the time the training thread waited for it."""
        before = prefetch.waited_s
        try:
            return prefetch.get()
        finally:
            self.counters["batch_wait_s"] += prefetch.waited_s - before

    # --- one update -------------------------------------------------------------------------

    def pretrain_update(self, demos) -> dict[str, float]:
        self.last_metrics = self.agent.pretrain(demos)
        self.counters["pretrain_updates"] += 1
        self.counters["updates"] = self.agent.step
        return self.last_metrics

    def update(self, batches: UpdateBatches) -> dict[str, float]:
        """One online update; weights every publish_every updates."""
        start = self.clock()
        metrics = self.last_metrics = self.agent.train(batches.main, batches.positive)
        self.counters["train_s"] += self.clock() - start
        self.counters["updates"] = self.agent.step
        self.counters["demo_sequences"] += batches.demo_sequences
        if metrics.get("skipped", 0.0):
            self.counters["skipped_updates"] += 1
        if self.agent.step % self.settings.publish_every == 0:
            self.publish()
        return metrics

    # --- the in-process cadence -------------------------------------------------------------

    @property
    def env_steps_per_update(self) -> float:
        """Env steps one update pays for at the config's train ratio (replayed steps per env
        step): batch x length / ratio."""
        runtime = self.agent.config.runtime
        return runtime.batch_size * runtime.sequence_length / runtime.train_ratio

    def owe(self, env_steps: int) -> None:
        """Owe the updates the config's train ratio asks for `env_steps` new env steps."""
        self._owed += env_steps / self.env_steps_per_update

    def train_owed(self) -> int:
        """Do the whole updates owed, sampling in this thread; how many were done."""
        done = 0
        while self._owed >= 1.0:
            batches = self.batches.update(self.stop_event)
            if batches is None:
                raise RuntimeError("the replay gave no batch for an update that is owed")
            self.update(batches)
            self._owed, done = self._owed - 1.0, done + 1
        return done

    # --- out --------------------------------------------------------------------------------

    def publish(self) -> None:
        """Hand the acting weights to the sink (none in process)."""
        if self.sink is None:
            return
        payload, digest = weights_codec.encode(self.agent.acting_weights())
        self.sink(WeightsOut(self.versions.next(), self.agent.step, self.agent.config_hash, digest,
                             payload))

    def save_checkpoint(self) -> None:
        if self.checkpoints is None:
            return
        path = self.checkpoints.next_path(self.agent.step)
        self.agent.save_checkpoint(path)
        self.checkpoints.commit(path)
        self.log.info(f"checkpoint {path.name} at update {self.agent.step}")

    def log_progress(self, metrics: dict[str, float], rate: float, wait: float) -> None:
        """A progress line and a metrics row; `wait`: the share of the time since the last one
        that training waited for batches."""
        steps = int(self.replay_stats().get("steps", 0))
        eta, left = "", self.settings.max_updates - self.agent.step
        if self.settings.max_updates and rate > 0:
            eta = f" | ETA {format_duration(left / rate)}"
        losses = " ".join(f"{k.split('/')[-1]} {v:.3g}" for k, v in list(metrics.items())[:4])
        self.log.info(f"update {self.agent.step} | {rate:.2f} upd/s | waiting for data "
                      f"{100 * wait:.0f}% | replay {steps} steps | {losses}{eta}")
        if self.metrics is not None:
            self.metrics.write(self.agent.step, {**metrics, "updates_per_s": rate,
                                                 "batch_wait_fraction": wait,
                                                 "replay_steps": float(steps)})

    def close(self) -> None:
        if self.metrics is not None:
            self.metrics.close()
