"""The BC floor tool: demo dataset, the MLP policy, a whole cell on the point mass, caching of
finished cells, and the CSV / markdown it writes."""

import math

import numpy as np
import pytest

from myoe_agent.core.data import episode_io
from myoe_lab import bc_floor


def episode(steps: int, success_at: int | None, action_scale: float = 1.0) -> dict:
    rng = np.random.default_rng(steps)
    success = np.zeros(steps, bool)
    if success_at is not None:
        success[success_at] = True
    action = (rng.uniform(-1, 1, (steps, 2)) * action_scale).astype(np.float32)
    action[-1] = 0.0
    return {"state": rng.normal(size=(steps, 3)).astype(np.float32),
            "goal": np.ones((steps, 2), np.float32), "action": action,
            "reward": np.zeros(steps, np.float32), "success": success,
            "is_first": np.arange(steps) == 0, "is_last": np.arange(steps) == steps - 1,
            "is_terminal": np.zeros(steps, bool)}


def test_demo_dataset_drops_last_rows_clips_and_counts_successes(tmp_path):
    episode_io.save_episode(tmp_path / "demo-000.safetensors", episode(10, 4, 3.0), {})
    episode_io.save_episode(tmp_path / "demo-001.safetensors", episode(6, None), {})
    low, high = np.full(2, -1.0), np.full(2, 1.0)
    obs, act, successes = bc_floor.demo_dataset(tmp_path, low, high)
    assert obs.shape == (9 + 5, 3 + 2)  # state and goal, every row that has an action
    assert act.shape == (14, 2) and act.min() >= -1 and act.max() <= 1
    assert np.abs(act[:9]).max() == 1.0  # the scaled-up expert actions were clipped
    assert successes == 1
    with pytest.raises(ValueError, match="no episode files"):
        bc_floor.demo_dataset(tmp_path / "empty", low, high)


def test_policy_input_needs_state():
    with pytest.raises(ValueError, match="needs state observations"):
        bc_floor.policy_input({"image/front": np.zeros((1, 8, 8, 3), np.uint8)})
    assert bc_floor.policy_input({"state": np.ones(3), "goal": None}).shape == (3,)


def test_mlp_policy_fits_a_smooth_mapping():  # one torch thread: conftest, as the tool runs
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(400, 4)).astype(np.float32) * [1, 10, 0.1, 1] + [0, 5, 0, 0]
    act = np.tanh(np.stack([obs[:, 0] - obs[:, 2] * 5, (obs[:, 1] - 5) / 10], 1))
    settings = bc_floor.FloorSettings(train_steps=600, hidden=64)
    policy = bc_floor.MLPPolicy(obs, act, settings, seed=0)
    untrained = np.mean([(policy.act(o) - a) ** 2 for o, a in zip(obs[:50], act[:50])])
    loss = policy.fit(obs, act, settings, seed=0)
    trained = np.mean([(policy.act(o) - a) ** 2 for o, a in zip(obs[:50], act[:50])])
    assert loss < 0.01 and trained < 0.1 * untrained


def test_settings_are_checked():
    with pytest.raises(ValueError, match="train_steps must be at least 1"):
        bc_floor.FloorSettings(train_steps=0)
    with pytest.raises(ValueError, match="lr must be positive"):
        bc_floor.FloorSettings(lr=0.0)


def test_a_point_mass_cell_trained_beats_untrained(tmp_path):
    def cell(steps: int) -> bc_floor.FloorResult:
        settings = bc_floor.FloorSettings(robot="pointmass", episode_steps=50, train_steps=steps,
                                          episodes=20)
        return bc_floor.measure("pointmass", "reach", 0.0, 0, settings, tmp_path / str(steps))

    trained, untrained = cell(500), cell(1)
    assert (trained.demos, trained.demo_successes) == (5, 5)
    assert trained.demo_steps == 5 * 50 and trained.episodes == 20
    assert trained.success >= untrained.success + 0.2


def test_finished_cells_are_reused(tmp_path, monkeypatch):
    settings = bc_floor.FloorSettings(robot="pointmass", episode_steps=30, demos=2,
                                      train_steps=50, episodes=3)
    first = bc_floor.measure_all(["reach"], [0.0], [0], settings, tmp_path)

    def no_second_measurement(*args, **kwargs):
        raise AssertionError("a finished cell was measured again")

    monkeypatch.setattr(bc_floor, "measure", no_second_measurement)
    assert bc_floor.measure_all(["reach"], [0.0], [0], settings, tmp_path) == first


def result(task: str, noise: float, seed: int, success: float) -> bc_floor.FloorResult:
    return bc_floor.FloorResult("metaworld", task, noise, seed, 5, 4, 700, 2000, 50, success,
                                -100.0, 12.0)


def test_csv_merge_and_table(tmp_path):
    old = [result("reach-v3", 0.0, 0, 0.2), result("reach-v3", 0.0, 1, 0.4)]
    new = [result("reach-v3", 0.0, 1, 0.6), result("reach-v3", 0.3, 0, 0.1),
           result("drawer-close-v3", 0.0, 0, 1.0)]
    merged = bc_floor.merge(old, new)
    assert len(merged) == 4  # reach seed 1 at noise 0 was replaced
    bc_floor.write_csv(merged, tmp_path / "f.csv")
    back = bc_floor.read_csv(tmp_path / "f.csv")
    assert back == merged
    floor = bc_floor.floor_by_task(back, 0.0)
    assert floor["reach-v3"] == (pytest.approx(0.4), pytest.approx(0.2))
    assert floor["drawer-close-v3"] == (1.0, 0.0)
    assert math.isclose(bc_floor.floor_by_task(back, 0.3)["reach-v3"][0], 0.1)
    table = bc_floor.markdown_table(back, bc_floor.FloorSettings())
    assert "| reach-v3 | 0.40 ± 0.20 | 8/10 | 0.10 ± 0.00 | 4/5 |" in table
    assert "| drawer-close-v3 | 1.00 ± 0.00 | 4/5 |  |  |" in table


def test_read_csv_refuses_other_files(tmp_path):
    (tmp_path / "x.csv").write_text("task,success\nreach-v3,0.5\n")
    with pytest.raises(ValueError, match="not a bc_floor CSV"):
        bc_floor.read_csv(tmp_path / "x.csv")


def test_noisy_demos_never_come_from_the_noise_free_bags(tmp_path, monkeypatch):
    from myoe_lab import expert_demos

    monkeypatch.setattr(expert_demos, "shipped_bag_dir", lambda robot, task: tmp_path / "bags")
    settings = bc_floor.FloorSettings(robot="pointmass", episode_steps=20, demos=2)
    out = bc_floor.prepare_cell_demos("pointmass", "reach", 0.3, 0, settings, tmp_path / "d")
    files = sorted(out.glob("*.safetensors"))
    assert len(files) == 2
    assert all(episode_io.load_episode(f)[1]["noise_std"] == 0.3 for f in files)
