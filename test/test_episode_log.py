"""The protocol's bookkeeping: which episodes count, the last-N window, eval rounds, the CSV,
and the mean/std over seeds the report makes of them."""

import math

import pytest

from myoe_lab import episode_log
from myoe_lab.report import mean_std


def row(mode: str, success: bool, env_steps: int = 0, ret: float = 0.0, episode_id: int = 0,
        length: int = 150) -> episode_log.EpisodeRow:
    return episode_log.EpisodeRow(actor="a0/actor", episode_id=episode_id, mode=mode,
                                  train_episodes=0, eval_episodes=0, env_steps=env_steps,
                                  train_env_steps=env_steps, eval_env_steps=0,
                                  episode_return=ret, success=success, length=length,
                                  policy_version=0, wall_s=0.0)


def test_only_eval_episodes_count():
    rows = [row("train", True)] * 7 + [row("eval", False)] * 3
    assert episode_log.last_n_success(rows, 100) == (0.0, 3)
    assert episode_log.last_n_success(rows, 100, mode="train") == (1.0, 7)


def test_last_n_window_takes_the_latest_eval_episodes():
    # 10 failed eval episodes, then train episodes between, then 4 successful ones
    rows = [row("eval", False)] * 10 + [row("train", False)] * 5 + [row("eval", True)] * 4
    assert episode_log.last_n_success(rows, 4) == (1.0, 4)
    assert episode_log.last_n_success(rows, 5) == (0.8, 5)
    rate, count = episode_log.last_n_success(rows, 100)  # fewer than N: all of them
    assert count == 14 and rate == pytest.approx(4 / 14)


def test_no_eval_episode_is_nan_over_zero():
    rate, count = episode_log.last_n_success([row("train", True)], 100)
    assert math.isnan(rate) and count == 0


def test_eval_rounds_group_consecutive_evals_and_drop_a_partial_round():
    rows = [row("train", False, 150)]
    rows += [row("eval", s, 150 + 150 * (i + 1), ret=-r)
             for i, (s, r) in enumerate([(True, 10), (False, 150), (True, 20)])]
    rows += [row("train", False, 750)]
    rows += [row("eval", True, 900, ret=-5), row("eval", True, 1050, ret=-7),
             row("eval", False, 1200, ret=-150), row("eval", True, 1350, ret=-1)]
    rounds = episode_log.eval_rounds(rows, 3)
    assert len(rounds) == 2  # the 7th eval episode starts a round that is not complete
    assert rounds[0] == (600, pytest.approx(2 / 3), pytest.approx(-60.0))
    assert rounds[1] == (1200, pytest.approx(2 / 3), pytest.approx(-54.0))


def test_csv_round_trip(tmp_path):
    rows = [row("train", False, 150, -150.0, 0), row("eval", True, 300, -12.5, 1, length=40)]
    episode_log.write_csv(rows, tmp_path / "results.csv")
    assert episode_log.read_csv(tmp_path / "results.csv") == rows


def test_mean_and_std_over_seeds():
    mean, std = mean_std([0.8, 0.6, 1.0, 0.6])
    assert mean == pytest.approx(0.75)
    # population std: deviations 0.05, -0.15, 0.25, -0.15
    assert std == pytest.approx(math.sqrt((0.05 ** 2 + 2 * 0.15 ** 2 + 0.25 ** 2) / 4))
    assert mean_std([0.5]) == (0.5, 0.0)
    mean, std = mean_std([0.2, float("nan"), 0.4])  # a run without eval episodes: missing
    assert (mean, std) == (pytest.approx(0.3), pytest.approx(0.1))
    assert all(math.isnan(v) for v in mean_std([]))


def test_train_and_eval_steps_are_counted_apart_and_old_csvs_get_them(tmp_path):
    import types

    from myoe_lab.protocol import Protocol
    from myoe_lab.run_record import Progress
    progress = Progress(Protocol(env_steps=1000, eval_episodes=2))
    total = 0
    for mode, length in [("train", 150), ("eval", 100), ("eval", 120), ("train", 90)]:
        total += length
        progress.on_result(types.SimpleNamespace(
            actor="a0/actor", episode_id=0, mode=mode, train_episodes=0, eval_episodes=0,
            env_steps=total, episode_return=0.0, success=False, length=length,
            policy_version=0))
    rows = progress.rows
    assert [r.train_env_steps for r in rows] == [150, 150, 150, 240]
    assert [r.eval_env_steps for r in rows] == [0, 100, 220, 220]
    assert rows[-1].env_steps == 460 and progress.train_steps == 240
    # a results.csv from before the two columns: counted from the lengths in file order
    path = tmp_path / "results.csv"
    episode_log.write_csv(rows, path)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    drop = [header.index("train_env_steps"), header.index("eval_env_steps")]
    path.write_text("\n".join(",".join(v for i, v in enumerate(line.split(",")) if i not in drop)
                              for line in lines) + "\n")
    assert episode_log.read_csv(path) == rows
    assert episode_log.first_n_success(rows, 1) == (0.0, 1)
