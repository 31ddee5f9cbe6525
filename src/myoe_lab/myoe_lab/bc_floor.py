"""The behaviour-cloning floor of a task: how well plain BC from the five demos does on its own.

  ./myoe run myoe_lab bc_floor --tasks drawer-close-v3 reach-v3 --noise 0 0.3 --seeds 0 1 \
      --out docs/bc_floor

Per task, demo-noise setting and seed: the five expert episodes the evaluation protocol would
use (`expert_demos.prepare_demos`, same episode length and seed conventions as `evaluate`), a
plain MLP policy (state -> action, 256x256 ReLU, MSE on the clipped expert actions) trained
in-process for a fixed number of gradient steps, then evaluated deterministically on fresh
episodes whose goal is re-drawn at every reset. A table of those tells which tasks BC already
solves (and so say nothing about MYOE). Each cell's result is kept in the work directory, so a
second call only runs the missing cells; the table goes to <out>.csv and <out>.md.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from myoe_agent.core.data import episode_io

EVAL_SEED_OFFSET = 10_000  # eval episodes draw goals from a stream the demos never used
CSV_FIELDS = ("robot", "task", "noise", "seed", "demos", "demo_successes", "demo_steps",
              "train_steps", "episodes", "success", "mean_return", "wall_s")


@dataclasses.dataclass(frozen=True)
class FloorSettings:
    """What every cell of the measurement shares."""

    robot: str = "metaworld"
    episode_steps: int = 150   # as evaluate.Protocol
    demos: int = 5
    train_steps: int = 2000
    batch_size: int = 256
    hidden: int = 256
    lr: float = 1e-3
    episodes: int = 50         # deterministic evaluation episodes
    threads: int = 1

    def __post_init__(self) -> None:
        for name in ("episode_steps", "demos", "train_steps", "batch_size", "hidden",
                     "episodes", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"lr must be positive, got {self.lr}")


@dataclasses.dataclass
class FloorResult:
    """One cell: BC's success rate on a task with one demo setting and seed."""

    robot: str
    task: str
    noise: float
    seed: int
    demos: int
    demo_successes: int
    demo_steps: int
    train_steps: int
    episodes: int
    success: float
    mean_return: float
    wall_s: float


def demo_dataset(demo_dir: Path, low: np.ndarray, high: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, int]:
    """(observations [N, D], clipped actions [N, A], successful episodes) of a demo directory;
    every row but an episode's last (which has no action) is a sample."""
    files = sorted(demo_dir.glob("*.safetensors"))
    if not files:
        raise ValueError(f"no episode files in {demo_dir}")
    obs, act, successes = [], [], 0
    for path in files:
        episode, _ = episode_io.load_episode(path)
        obs.append(policy_input(episode)[:-1])
        act.append(np.clip(episode["action"][:-1], low, high))
        successes += bool(episode["success"].any())
    return np.concatenate(obs), np.concatenate(act).astype(np.float32), successes


def policy_input(columns: dict) -> np.ndarray:
    """What the BC policy sees: the state vector, and the goal vector where there is one."""
    if "state" not in columns:
        raise ValueError("the BC floor needs state observations (the episodes have no 'state')")
    parts = [np.asarray(columns["state"], np.float32)]
    if columns.get("goal") is not None:
        parts.append(np.asarray(columns["goal"], np.float32))
    return np.concatenate(parts, axis=-1)


class MLPPolicy:
    """A normalised-input MLP regressor of actions; deterministic (the mean) at evaluation."""

    def __init__(self, obs: np.ndarray, act: np.ndarray, settings: FloorSettings,
                 seed: int) -> None:
        import torch

        torch.manual_seed(seed)
        self.mean = obs.mean(0)
        self.std = np.maximum(obs.std(0), 1e-3)
        h = settings.hidden
        self.net = torch.nn.Sequential(
            torch.nn.Linear(obs.shape[1], h), torch.nn.ReLU(), torch.nn.Linear(h, h),
            torch.nn.ReLU(), torch.nn.Linear(h, act.shape[1]))

    def fit(self, obs: np.ndarray, act: np.ndarray, settings: FloorSettings,
            seed: int) -> float:
        """Adam on the MSE to the expert actions; returns the final loss."""
        import torch

        x = torch.as_tensor((obs - self.mean) / self.std, dtype=torch.float32)
        y = torch.as_tensor(act, dtype=torch.float32)
        optim = torch.optim.Adam(self.net.parameters(), lr=settings.lr)
        gen = torch.Generator().manual_seed(seed)
        loss = torch.zeros(())
        for _ in range(settings.train_steps):
            idx = torch.randint(0, len(x), (min(settings.batch_size, len(x)),), generator=gen)
            loss = torch.nn.functional.mse_loss(self.net(x[idx]), y[idx])
            optim.zero_grad(set_to_none=True)
            loss.backward()
            optim.step()
        return float(loss.detach())

    def act(self, obs: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            x = torch.as_tensor((obs - self.mean) / self.std, dtype=torch.float32)[None]
            return self.net(x)[0].numpy()


def rollout_success(policy: MLPPolicy, robot: str, task: str, settings: FloorSettings,
                    seed: int) -> tuple[float, float]:
    """(success rate, mean return) of `policy` over fresh episodes; an episode succeeds if the
    task's success signal was on at any step."""
    from myoe_sim_bridge.envs.registry import make_env

    env = make_env(robot, task, seed=EVAL_SEED_OFFSET + seed,
                   max_episode_steps=settings.episode_steps)
    low = np.asarray(env.spec.action_low, np.float32)
    high = np.asarray(env.spec.action_high, np.float32)
    wins, returns = 0, []
    try:
        for _ in range(settings.episodes):
            obs, success, total = env.reset(), False, 0.0
            while not obs["is_last"]:
                action = np.clip(policy.act(policy_input(obs)), low, high)
                obs = env.step(action)
                success, total = success or bool(obs["success"]), total + float(obs["reward"])
            wins += success
            returns.append(total)
    finally:
        env.close()
    return wins / settings.episodes, float(np.mean(returns))


def prepare_cell_demos(robot: str, task: str, noise: float, seed: int, settings: FloorSettings,
                       out: Path) -> Path:
    """The demos of one cell: as `evaluate` prepares them, except that noisy demos are always
    recorded from the (noisy) scripted expert, since shipped bags hold noise-free ones."""
    from myoe_lab import expert_demos

    if noise > 0 and expert_demos.shipped_bag_dir(robot, task) is not None:
        out.mkdir(parents=True, exist_ok=True)
        if len(list(out.glob("*.safetensors"))) < settings.demos:
            expert_demos.record_scripted(robot, task, out, settings.demos, seed,
                                         settings.episode_steps, noise, ())
        return out
    return expert_demos.prepare_demos(robot, task, out, count=settings.demos, seed=seed,
                                      max_episode_steps=settings.episode_steps,
                                      noise_std=noise)


def measure(robot: str, task: str, noise: float, seed: int, settings: FloorSettings,
            work_dir: Path) -> FloorResult:
    """Demos, training and evaluation of one cell."""
    import torch

    from myoe_sim_bridge.envs.registry import make_env

    torch.set_num_threads(settings.threads)
    start = time.monotonic()
    demo_dir = prepare_cell_demos(robot, task, noise, seed, settings, work_dir / "demos")
    probe = make_env(robot, task, seed=seed, max_episode_steps=settings.episode_steps)
    low, high = np.asarray(probe.spec.action_low), np.asarray(probe.spec.action_high)
    probe.close()
    obs, act, successes = demo_dataset(demo_dir, low, high)
    policy = MLPPolicy(obs, act, settings, seed)
    policy.fit(obs, act, settings, seed)
    success, mean_return = rollout_success(policy, robot, task, settings, seed)
    return FloorResult(robot=robot, task=task, noise=noise, seed=seed,
                       demos=len(list(demo_dir.glob("*.safetensors"))),
                       demo_successes=successes, demo_steps=len(obs),
                       train_steps=settings.train_steps, episodes=settings.episodes,
                       success=success, mean_return=round(mean_return, 2),
                       wall_s=round(time.monotonic() - start, 1))


def cell_dir(work_dir: Path, task: str, noise: float, seed: int) -> Path:
    return work_dir / task / f"noise{noise:g}" / f"seed{seed}"


def measure_all(tasks: list[str], noises: list[float], seeds: list[int],
                settings: FloorSettings, work_dir: Path, force: bool = False
                ) -> list[FloorResult]:
    """Every (task, noise, seed) cell, reusing finished ones (result.json) unless `force`."""
    from tqdm import tqdm

    cells = [(t, n, s) for t in tasks for n in noises for s in seeds]
    results = []
    bar = tqdm(cells, desc="bc floor", unit="cell", file=sys.stdout, dynamic_ncols=True)
    for task, noise, seed in bar:
        bar.set_postfix_str(f"{task} noise {noise:g} seed {seed}")
        directory = cell_dir(work_dir, task, noise, seed)
        done = directory / "result.json"
        if done.exists() and not force:
            results.append(FloorResult(**json.loads(done.read_text())))
            continue
        result = measure(settings.robot, task, noise, seed, settings, directory)
        done.write_text(json.dumps(dataclasses.asdict(result), indent=2) + "\n")
        bar.write(f"[bc_floor] {task} noise {noise:g} seed {seed}: success {result.success:.2f}"
                  f" (demos {result.demo_successes}/{result.demos} successful, "
                  f"{result.wall_s:.0f} s)")
        results.append(result)
    return results


def write_csv(results: list[FloorResult], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        writer.writeheader()
        for r in results:
            writer.writerow(dataclasses.asdict(r))


def read_csv(path: str | Path) -> list[FloorResult]:
    """The rows `write_csv` wrote."""
    types = {f.name: f.type for f in dataclasses.fields(FloorResult)}
    out = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            missing = sorted(set(types) - set(row))
            if missing:
                raise ValueError(f"{path} is not a bc_floor CSV: it lacks columns {missing}")
            out.append(FloorResult(**{k: {"int": int, "float": float}.get(types[k], str)(row[k])
                                      for k in types}))
    return out


def floor_by_task(results: list[FloorResult], noise: float) -> dict[str, tuple[float, float]]:
    """task -> (mean, std over seeds) of BC's success with demos of this noise."""
    by_task: dict[str, list[float]] = {}
    for r in results:
        if math.isclose(r.noise, noise):
            by_task.setdefault(r.task, []).append(r.success)
    return {t: (statistics.fmean(v), statistics.pstdev(v)) for t, v in by_task.items()}


def markdown_table(results: list[FloorResult], settings: FloorSettings) -> str:
    """Rows tasks, one column per demo noise: BC success mean ± std over seeds, demo successes."""
    noises = sorted({r.noise for r in results})
    seeds = sorted({r.seed for r in results})
    head = "| task | " + " | ".join(f"BC floor, demo noise {n:g} | demos ok" for n in noises)
    lines = [head + " |", "|---" * (1 + 2 * len(noises)) + "|"]
    for task in dict.fromkeys(r.task for r in results):
        cells = []
        for noise in noises:
            chosen = [r for r in results if r.task == task and math.isclose(r.noise, noise)]
            if not chosen:
                cells += ["", ""]
                continue
            mean, std = floor_by_task(chosen, noise)[task]
            ok = sum(r.demo_successes for r in chosen)
            cells += [f"{mean:.2f} ± {std:.2f}", f"{ok}/{sum(r.demos for r in chosen)}"]
        lines.append(f"| {task} | " + " | ".join(cells) + " |")
    note = (f"\nBC: MLP {settings.hidden}x{settings.hidden}, MSE on clipped expert actions, "
            f"{settings.train_steps} Adam steps (batch {settings.batch_size}, lr {settings.lr:g}"
            f"), {settings.demos} demos of up to {settings.episode_steps} steps, "
            f"{settings.episodes} deterministic eval episodes per seed (fresh goals), seeds "
            f"{', '.join(map(str, seeds))}; mean ± std over seeds. 'demos ok': demos that "
            f"reached success, over all seeds of the cell ({settings.demos} per seed, so it also "
            "tells how many seeds a cell has).\n")
    return "\n".join(lines) + "\n" + note


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="metaworld")
    parser.add_argument("--tasks", nargs="+", required=True)
    parser.add_argument("--noise", nargs="+", type=float, default=[0.0],
                        help="std of the noise on the experts' actions (0: perfect demos)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    defaults = FloorSettings()
    for name in ("episode_steps", "demos", "train_steps", "batch_size", "hidden", "lr",
                 "episodes", "threads"):
        value = getattr(defaults, name)
        parser.add_argument("--" + name.replace("_", "-"), type=type(value), default=value)
    parser.add_argument("--work-dir", default="runs/bc_floor", help="demos and per-cell results")
    parser.add_argument("--out", default="docs/bc_floor",
                        help="write <out>.csv and <out>.md (merged with the cells already "
                             "in <out>.csv)")
    parser.add_argument("--force", action="store_true", help="re-measure finished cells")
    args = parser.parse_args(argv)
    try:
        settings = FloorSettings(robot=args.robot, **{
            k: getattr(args, k) for k in ("episode_steps", "demos", "train_steps",
                                          "batch_size", "hidden", "lr", "episodes",
                                          "threads")})
    except ValueError as err:
        parser.error(str(err))
    results = measure_all(args.tasks, args.noise, args.seeds, settings, Path(args.work_dir),
                          args.force)
    out = Path(args.out)
    results = merge(read_csv(out.with_suffix(".csv")) if out.with_suffix(".csv").exists()
                    else [], results)
    write_csv(results, out.with_suffix(".csv"))
    table = markdown_table(results, settings)
    out.with_suffix(".md").write_text(
        "# BC floor\n\nPlain behaviour cloning from the five expert demos each run of the "
        "evaluation protocol gets, per task and demo noise (written by `./myoe run myoe_lab "
        "bc_floor`; the commands are in docs/results.md).\n\n" + table)
    print(table, flush=True)
    return 0


def merge(old: list[FloorResult], new: list[FloorResult]) -> list[FloorResult]:
    """`old` with the cells of `new` added or replaced (same robot, task, noise, seed)."""
    def key(r: FloorResult) -> tuple:
        return r.robot, r.task, round(r.noise, 6), r.seed

    merged = {key(r): r for r in old}
    merged.update({key(r): r for r in new})
    return list(merged.values())


if __name__ == "__main__":
    sys.exit(main())
