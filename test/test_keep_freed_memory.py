"""core.runtime.keep_freed_memory: glibc's malloc told to keep freed memory, a no-op elsewhere."""

import platform

import pytest

from myoe_agent.core.runtime import keep_freed_memory as kfm


@pytest.fixture
def fresh(monkeypatch):
    """The helper as if not yet called in this process."""
    monkeypatch.setattr(kfm, "_applied", None)
    return kfm


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="needs glibc")
def test_applies_on_glibc_once(fresh, monkeypatch):
    assert fresh.keep_freed_memory() is True
    monkeypatch.setattr(fresh, "_glibc", None)  # a second call does not set anything again
    assert fresh.keep_freed_memory() is True


def test_is_a_no_op_without_glibc(fresh, monkeypatch):
    monkeypatch.setattr(platform, "libc_ver", lambda *a, **k: ("", ""))
    assert fresh.keep_freed_memory() is False
    assert fresh.keep_freed_memory() is False


def test_a_refused_setting_says_not_applied(fresh, monkeypatch, caplog):
    class Refusing:
        calls: list = []

        def mallopt(self, param, value):
            self.calls.append((param, value))
            return 0

    lib = Refusing()
    monkeypatch.setattr(fresh, "_glibc", lambda: lib)
    assert fresh.keep_freed_memory() is False
    assert lib.calls[0] == (fresh.M_MMAP_MAX, 0)
    assert "refused" in caplog.text


def test_the_learner_loop_applies_it(monkeypatch):
    from myoe_agent.core.loops import learner_loop
    calls = []
    monkeypatch.setattr(learner_loop, "keep_freed_memory", lambda: calls.append(1) or True)

    class Runtime:
        pretrain_updates, demo_fraction = 0, 0.0

    class FakeAgent:
        config = type("C", (), {"runtime": Runtime})
        batch_size = 4

    learner_loop.LearnerLoop(FakeAgent(), learner_loop.LearnerSettings(run_dir=""),
                             lambda *a, **k: None, None, None)
    assert calls == [1]
