"""Per-episode results (from the actors' episode_result topic) as rows, CSV and summary figures."""

from __future__ import annotations

import csv
import dataclasses
import os
from pathlib import Path

from myoe_lab.results_pack import open_text

# env_steps: every step the actor took (train and eval); train_env_steps and eval_env_steps:
# the run's training and evaluation steps so far, this episode included (curves and budgets
# count training steps)
FIELDS = ("actor", "episode_id", "mode", "train_episodes", "eval_episodes", "env_steps",
          "train_env_steps", "eval_env_steps", "episode_return", "success", "length",
          "policy_version", "wall_s")


@dataclasses.dataclass
class EpisodeRow:
    actor: str
    episode_id: int
    mode: str
    train_episodes: int
    eval_episodes: int
    env_steps: int
    train_env_steps: int
    eval_env_steps: int
    episode_return: float
    success: bool
    length: int
    policy_version: int
    wall_s: float

    @classmethod
    def from_msg(cls, msg, wall_s: float, train_env_steps: int,
                 eval_env_steps: int) -> EpisodeRow:
        """A row from an EpisodeResult; the run's train and eval step counts are the
        caller's (they count every actor's episodes, this one included)."""
        return cls(actor=msg.actor, episode_id=int(msg.episode_id), mode=msg.mode,
                   train_episodes=int(msg.train_episodes), eval_episodes=int(msg.eval_episodes),
                   env_steps=int(msg.env_steps), train_env_steps=int(train_env_steps),
                   eval_env_steps=int(eval_env_steps), episode_return=float(msg.episode_return),
                   success=bool(msg.success), length=int(msg.length),
                   policy_version=int(msg.policy_version), wall_s=round(wall_s, 2))


def write_csv(rows: list[EpisodeRow], path: str | os.PathLike) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow(dataclasses.asdict(row))


def read_csv(path: str | os.PathLike) -> list[EpisodeRow]:
    """Rows of a results.csv (or of its grid's pack, results_pack); one written before the
    train_env_steps / eval_env_steps columns existed gets them counted from the episodes'
    lengths in file order."""
    with open_text(path) as f:
        out = []
        counted = {"train": 0, "eval": 0}
        for r in csv.DictReader(f):
            counted[r["mode"]] = counted.get(r["mode"], 0) + int(r["length"])
            out.append(EpisodeRow(
                actor=r["actor"], episode_id=int(r["episode_id"]), mode=r["mode"],
                train_episodes=int(r["train_episodes"]), eval_episodes=int(r["eval_episodes"]),
                env_steps=int(r["env_steps"]),
                train_env_steps=int(r.get("train_env_steps") or counted["train"]),
                eval_env_steps=int(r.get("eval_env_steps") or counted["eval"]),
                episode_return=float(r["episode_return"]),
                success=r["success"] in ("True", "true", "1"), length=int(r["length"]),
                policy_version=int(r["policy_version"]), wall_s=float(r["wall_s"])))
        return out


def last_n_success(rows: list[EpisodeRow], n: int, mode: str = "eval") -> tuple[float, int]:
    """Success rate over the last `n` episodes of `mode` (the paper's headline figure), and how
    many episodes it is over (fewer than n early in a run)."""
    return _success_rate([r for r in rows if r.mode == mode][-n:])


def first_n_success(rows: list[EpisodeRow], n: int, mode: str = "eval") -> tuple[float, int]:
    """Success rate over the first `n` episodes of `mode` (for eval: the start, right after
    pretraining, against which last_n_success measures what was learned online)."""
    return _success_rate([r for r in rows if r.mode == mode][:n])


def last_n_return(rows: list[EpisodeRow], n: int, mode: str = "eval") -> float:
    """Mean return of the last `n` episodes of `mode` (the paper's cumulative reward of the
    picking table); nan without any."""
    chosen = [r.episode_return for r in rows if r.mode == mode][-n:]
    return sum(chosen) / len(chosen) if chosen else float("nan")


def _success_rate(chosen: list[EpisodeRow]) -> tuple[float, int]:
    if not chosen:
        return float("nan"), 0
    return sum(r.success for r in chosen) / len(chosen), len(chosen)


def eval_rounds(rows: list[EpisodeRow], round_size: int) -> list[tuple[int, float, float]]:
    """Consecutive eval episodes grouped into rounds: (training env steps at the round's end,
    success rate, mean return) per complete round."""
    evals = [r for r in rows if r.mode == "eval"]
    out = []
    for start in range(0, len(evals) - round_size + 1, round_size):
        group = evals[start:start + round_size]
        out.append((max(r.train_env_steps for r in group),
                    sum(r.success for r in group) / round_size,
                    sum(r.episode_return for r in group) / round_size))
    return out


def plot_learning_curve(rows: list[EpisodeRow], round_size: int, path: str | os.PathLike,
                        title: str) -> Path:
    """Eval success per round and train success (moving average) against env steps, as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(10, 3.8))
    rounds = eval_rounds(rows, round_size)
    if rounds:
        steps, success, returns = zip(*rounds)
        ax_s.plot(steps, success, "o-", color="tab:blue", label=f"eval ({round_size} episodes)")
        ax_r.plot(steps, returns, "o-", color="tab:blue", label="eval")
    train = [r for r in rows if r.mode == "train"]
    if train:
        window = 10
        xs = [r.train_env_steps for r in train]
        ys = [sum(t.success for t in train[max(0, i - window + 1):i + 1]) /
              len(train[max(0, i - window + 1):i + 1]) for i in range(len(train))]
        ax_s.plot(xs, ys, color="tab:orange", alpha=0.8, label=f"train (last {window})")
        ax_r.plot(xs, [r.episode_return for r in train], ".", color="tab:orange", alpha=0.5,
                  label="train")
    ax_s.set(xlabel="training env steps", ylabel="success rate", ylim=(-0.05, 1.05),
             title=title)
    ax_r.set(xlabel="training env steps", ylabel="episode return", title="return")
    for ax in (ax_s, ax_r):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
