"""Which expert episodes a run gets: the shipped noise-free bags, or a fresh (noisy) recording."""

from pathlib import Path

import pytest

from myoe_agent.core.data import episode_io
from myoe_lab.expert_demos import prepare_demos

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def repo_root(monkeypatch):
    monkeypatch.setenv("MYOE_ROOT", str(REPO))


def test_noise_free_run_converts_the_shipped_bags(tmp_path):
    out = prepare_demos("metaworld", "button-press-v3", tmp_path / "demos", count=5)
    files = sorted(out.glob("*.safetensors"))
    assert len(files) == 5
    episode, meta = episode_io.load_episode(files[0])
    assert "scripted" not in str(meta.get("source", ""))
    assert episode["is_expert"].all()


def test_noisy_demos_are_recorded_with_the_noise_not_taken_from_the_bags(tmp_path):
    out = prepare_demos("metaworld", "button-press-v3", tmp_path / "demos", count=2,
                        max_episode_steps=20, noise_std=0.3)
    files = sorted(out.glob("*.safetensors"))
    assert len(files) == 2
    for path in files:
        episode, meta = episode_io.load_episode(path)
        assert meta["source"].startswith("scripted:")
        assert meta["noise_std"] == 0.3
        assert len(episode["reward"]) == 21  # 20 steps: 21 observations
