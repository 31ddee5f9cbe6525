"""How fast the stack runs: every benchmark in one command, printed and written to a file.

  ./myoe run myoe_lab bench --out docs/bench.txt [--seconds 20] [--updates 5]

Sections, each figure beside the baseline it is a ratio to, measured in the same run:
  1. closed loop: env steps/s through the ROS graph (sim_bridge + actor processes over DDS)
     against the plain in-process loop with the same policy and simulator, for N = 1, 2, 4
     environments per sim bridge acted on in one batch, and at N = 2, 4 also with the bridge
     stepping them in 2 groups (the simulator steps one while the actor acts on the other),
     with the ratios graph / in-process and N / 1 (bench_graph);
  2. actor inference latency p50/p99 per batch of N = 1, 2, 4 observations, state and 64x64
     image (bench_graph);
  3. learner updates/s, parameters and peak memory per preset, CPU and (with a GPU) CUDA
     (bench_agent, one subprocess per preset);
  4. replay: insert and sample throughput in-process and over DDS, memory per 1e6 steps
     (bench_replay, as a subprocess);
  5. scaling: updates/s against batch size (cpu preset) and torch threads (tiny, cpu),
     updates/s and latency against image size (pixels_cpu), graph env steps/s against the
     number of actors (tiny preset);
  6. learner in the graph: updates/s of the learner node sampling the replay server over DDS
     (a filled replay), prefetching and not, against the same learner on in-process batches
     (bench_learner);
  7. the paper-size model: seconds per update of paper_12m with pixels and state only, 1 and 2
     threads, against a reference implementation's figures (bench_paper; the longest section).
The defaults keep the whole run under 15 minutes on 2 quiet CPU cores (section 7 alone takes
about 5); --seconds and --updates trade time for precision. The load average is printed with
each section: on a shared machine the figures move with it.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from myoe_agent.core.runtime.metrics_log import format_duration

STATE_PRESETS = ("tiny", "cpu")
PIXEL_PRESETS = ("pixels_cpu", "paper_12m")


class Report:
    """Lines printed as they come and kept for the output file (rewritten after each section)."""

    def __init__(self, out: Path | None) -> None:
        self.lines: list[str] = []
        self.out = out
        self.start = time.monotonic()

    def say(self, line: str = "") -> None:
        self.lines.append(line)
        print(line, flush=True)

    def section(self, title: str) -> None:
        load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
        self.say()
        self.say(f"== {title}  [load average {load}; {format_duration(self.elapsed)} in]")

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def flush(self) -> None:
        if self.out is not None:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self.out.write_text("\n".join(self.lines) + "\n")


def header(report: Report, args: argparse.Namespace) -> None:
    import torch

    from myoe_agent.core.model.precision import cpu_description
    from myoe_lab.run_record import git_commit

    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"
    report.say(f"bench: {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} CPUs "
               f"({platform.processor() or platform.machine()}), {gpu}, torch "
               f"{torch.__version__}, git {git_commit()}")
    report.say(f"cpu: {cpu_description()}")
    report.say(f"settings: --seconds {args.seconds:g} --updates {args.updates} "
               f"--heavy-updates {args.heavy_updates} --calls {args.calls} --threads "
               f"{args.threads} --replay-steps {args.replay_steps}; {args.task}, episodes of "
               f"{args.episode_steps} steps")


def closed_loop(report: Report, args: argparse.Namespace) -> None:
    from myoe_lab import bench_graph

    report.section(f"1. closed loop, preset {args.preset}, eval mode, 1 actor, N envs per "
                   "sim bridge (one batch message and one forward pass per step of the N; "
                   "with G groups, per group: the bridge steps one while the actor acts on "
                   "another)")

    def load() -> str:
        return "  [load " + ", ".join(f"{v:.1f}" for v in os.getloadavg()) + "]"

    bench_graph.closed_loop_rows(report.say, args.robot, args.task, args.preset,
                                 args.seconds, args.episode_steps, (1, 2, 4), load,
                                 groups=(1, 2))
    report.flush()
    report.say("the same, the graph's nodes with OMP_NUM_THREADS=1:")
    bench_graph.closed_loop_rows(report.say, args.robot, args.task, args.preset, args.seconds,
                                 args.episode_steps, (1, 2, 4), load, {"OMP_NUM_THREADS": "1"},
                                 (1, 2))


def latency(report: Report, args: argparse.Namespace) -> None:
    import torch

    from myoe_lab import bench_graph

    report.section("2. actor latency per batch (message decode + agent.act, batch of N, 1 "
                   "thread; targets at N=1: state 2 ms, image 10 ms)")
    torch.set_num_threads(1)
    for preset, cams in ((args.preset, ()), ("pixels_cpu", ("front",))):
        bench_graph.latency_rows(report.say, preset, cams, args.calls)


_ROWS: dict[tuple, dict | None] = {}  # bench_agent results of this run, reused by the scaling


def agent_row(preset: str, args: argparse.Namespace, device: str = "cpu",
              batch: int = 16, threads: int | None = None,
              timeout: float | None = None) -> dict | None:
    """bench_agent's measurement of one preset, in its own process (its own peak memory), or
    None if it failed or ran past --preset-timeout. The heavy paper_12m preset gets fewer
    timed updates (--heavy-updates)."""
    threads = threads or args.threads
    key = (preset, device, batch, threads)
    if key in _ROWS:
        return _ROWS[key]
    from myoe_lab.bench_agent import measure_in_child

    updates = args.heavy_updates if preset == "paper_12m" else args.updates
    _ROWS[key] = measure_in_child(
        ["--preset", preset, "--updates", str(updates), "--warmup", "1", "--acts", "50",
         "--device", device, "--threads", str(threads), "--batch", str(batch)],
        timeout or args.preset_timeout)
    return _ROWS[key]


def learner(report: Report, args: argparse.Namespace) -> None:
    import torch

    from myoe_lab.bench_agent import precision

    report.section(f"3. learner updates/s per preset (myoe, batch 16 x 64, {args.threads} torch "
                   "thread(s); median and best of the timed updates; CUDA where a GPU is lent)")
    cuda = torch.cuda.is_available()
    for preset in STATE_PRESETS + PIXEL_PRESETS:
        cpu = agent_row(preset, args)
        if cpu is None:
            report.say(f"{preset:<10} cpu   failed or ran past {args.preset_timeout:g} s")
            continue
        report.say(f"{preset:<10} cpu   {cpu['updates_per_s']:7.2f} updates/s (best "
                   f"{cpu['best_updates_per_s']:6.2f}, {precision(cpu)})   params "
                   f"{cpu['params']['total']:>11,}"
                   f"   peak {cpu['peak_mib']:6.0f} MiB RSS")
        if not cuda:
            report.say(f"{preset:<10} cuda  no GPU")
            continue
        gpu = agent_row(preset, args, device="cuda")
        if gpu is None:
            report.say(f"{preset:<10} cuda  failed or ran past {args.preset_timeout:g} s")
            continue
        report.say(f"{preset:<10} cuda  {gpu['updates_per_s']:7.2f} updates/s "
                   f"({precision(gpu)})   "
                   f"{gpu['updates_per_s'] / cpu['updates_per_s']:5.1f}x cpu   peak "
                   f"{gpu['peak_mib']:6.0f} MiB allocated")
        report.flush()


def replay(report: Report, args: argparse.Namespace) -> None:
    report.section(f"4. replay server: {args.replay_steps:,} steps, one 64x64 camera")
    cmd = [sys.executable, "-m", "myoe_lab.bench_replay", "--steps",
           str(args.replay_steps), "--ros"]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST"))
    for line in proc.stdout.splitlines():
        if line.startswith(("insert", "sample", "memory")):
            report.say(line)
    if proc.returncode:
        report.say(f"bench_replay failed (exit {proc.returncode}): {proc.stdout[-500:]}")


def pixel_row(size: int, args: argparse.Namespace) -> tuple[float, float, float]:
    """pixels_cpu with one size x size camera: updates/s, act p50 and p99 (ms)."""
    import torch

    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.runtime.agent import Agent
    from myoe_lab.synthetic import random_batch
    from myoe_robot_interface.spec import RobotSpec

    spec = RobotSpec(robot="bench", task="bench", state_dim=39, action_dim=4,
                     action_low=(-1.0,) * 4, action_high=(1.0,) * 4, camera_names=("front",),
                     image_height=size, image_width=size)
    torch.set_num_threads(args.threads)
    agent = Agent(load_config("pixels_cpu"), spec)
    batch = random_batch(spec, agent.batch_size, agent.sequence_length)
    agent.train(batch)
    times = []
    for _ in range(args.updates):
        start = time.perf_counter()
        agent.train(batch)
        times.append(time.perf_counter() - start)
    torch.set_num_threads(1)
    obs = {k: v[:1, 0] for k, v in batch.items() if k in spec.observation_shapes()}
    obs["is_first"] = np.array([False])
    state, acts = None, []
    for i in range(args.calls + 10):
        start = time.perf_counter()
        _, state = agent.act(obs, state, "train")
        if i >= 10:
            acts.append((time.perf_counter() - start) * 1e3)
    return (1.0 / float(np.median(times)), float(np.percentile(acts, 50)),
            float(np.percentile(acts, 99)))


def scaling(report: Report, args: argparse.Namespace) -> None:
    report.section("5. scaling (ratios to batch 16, to --threads, to 64x64, to 1 actor)")
    report.say("batch size, cpu preset, sequence 64:")
    rows = {b: agent_row("cpu", args, batch=b) for b in (8, 16, 32)}
    base = rows[16]
    for b, row in rows.items():
        if row is None or base is None:
            report.say(f"  batch {b:>2}: benchmark failed")
            continue
        ups = row["updates_per_s"]
        report.say(f"  batch {b:>2}: {ups:6.2f} updates/s (best {row['best_updates_per_s']:6.2f})"
                   f" = {ups * b * 64:6.0f} sampled steps/s   ratio "
                   f"{ups / base['updates_per_s']:.2f}   peak {row['peak_mib']:5.0f} MiB")
    report.flush()
    others = sorted({1, 2} - {args.threads})
    report.say(f"torch threads, batch 16 x 64, ratio to {args.threads} (a row that stalls past "
               f"{args.thread_timeout:g} s says so):")
    for preset in STATE_PRESETS:
        base = agent_row(preset, args)
        for t in [args.threads] + others:
            row = base if t == args.threads else agent_row(preset, args, threads=t,
                                                           timeout=args.thread_timeout)
            if row is None or base is None:
                report.say(f"  {preset:<5} {t} thread(s): failed or ran past "
                           f"{args.thread_timeout:g} s")
                continue
            report.say(f"  {preset:<5} {t} thread{'s' if t > 1 else ' '}: "
                       f"{row['updates_per_s']:6.2f} updates/s (best "
                       f"{row['best_updates_per_s']:6.2f})   ratio "
                       f"{row['updates_per_s'] / base['updates_per_s']:.2f}")
    report.flush()
    report.say("image size, pixels_cpu preset, one camera:")
    pix = {s: pixel_row(s, args) for s in (32, 64)}
    for s, (ups, p50, p99) in pix.items():
        report.say(f"  {s}x{s}: {ups:6.2f} updates/s (ratio {ups / pix[64][0]:.2f})   act p50 "
                   f"{p50:6.2f} ms (ratio {p50 / pix[64][1]:.2f})   p99 {p99:6.2f} ms")
    report.flush()
    report.say("actors, tiny preset, eval mode (robot + actor processes per actor, "
               "OMP_NUM_THREADS=1 in the nodes):")
    from myoe_lab import bench_graph

    speeds = {}
    for n in (1, 2):
        speeds[n] = bench_graph.graph_env_steps_per_s(n, args.robot, args.task, "tiny",
                                                      args.seconds, args.episode_steps,
                                                      {"OMP_NUM_THREADS": "1"})
        report.say(f"  {n} actor{'s' if n > 1 else ' '}: {speeds[n].text()} in total   ratio "
                   f"{speeds[n].mean / speeds[1].mean:.2f}")


def learner_graph(report: Report, args: argparse.Namespace) -> None:
    from myoe_lab import bench_learner

    report.section(f"6. learner in the graph (learner + replay_server processes over DDS) "
                   f"against in-process batches, preset {args.preset}")
    bench_learner.run(report.say, args.preset, args.seconds)


def paper(report: Report, args: argparse.Namespace) -> None:
    from myoe_lab import bench_paper

    report.section("7. paper_12m seconds per update, batch 16 x 64, imagination 15 (bench_paper)")
    bench_paper.run(report.say, args.heavy_updates)


SECTIONS = {"loop": closed_loop, "latency": latency, "learner": learner, "replay": replay,
            "scaling": scaling, "learner_graph": learner_graph, "paper": paper}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", help="also write the figures to this file")
    parser.add_argument("--robot", default="metaworld")
    parser.add_argument("--task", default="button-press-v3")
    parser.add_argument("--preset", default="cpu", help="preset of the closed loop")
    parser.add_argument("--episode-steps", type=int, default=150)
    parser.add_argument("--seconds", type=float, default=20.0, help="graph measuring windows")
    parser.add_argument("--updates", type=int, default=5, help="timed updates per row")
    parser.add_argument("--calls", type=int, default=300, help="latency samples")
    parser.add_argument("--threads", type=int, default=1, help="torch threads for updates "
                        "(1: on a shared 2-core machine two threads stall whenever other "
                        "processes hold the cores; the scaling section measures both)")
    parser.add_argument("--thread-timeout", type=float, default=60.0,
                        help="seconds the other thread count's row may take")
    parser.add_argument("--heavy-updates", type=int, default=2, help="timed paper_12m updates")
    parser.add_argument("--preset-timeout", type=float, default=150.0,
                        help="seconds one preset's measurement may take")
    parser.add_argument("--replay-steps", type=int, default=10_000)
    parser.add_argument("--only", nargs="+", choices=sorted(SECTIONS), help="some sections")
    args = parser.parse_args(argv)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from myoe_robot_interface.ros_domain import claim_domain_id

    claim_domain_id()  # no other graph's /a0/actor answers our stats calls; children inherit it
    report = Report(Path(args.out) if args.out else None)
    header(report, args)
    for name in args.only or SECTIONS:
        try:
            SECTIONS[name](report, args)
        except Exception as err:  # one broken measurement must not lose the others
            report.say(f"section {name} failed: {type(err).__name__}: {err}")
        report.flush()
    report.section("done")
    report.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
