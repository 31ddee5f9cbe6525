"""core.runtime.weights_version: the published weights' version goes on across learner processes
of one run directory, counts in memory without one, and refuses a file that holds no version."""

from __future__ import annotations

import pytest

from myoe_agent.core.runtime.weights_version import FILE_NAME, WeightsVersion


def test_the_count_goes_on_in_the_same_run_directory(tmp_path):
    first = WeightsVersion(tmp_path / "run")
    assert first.value == 0 and [first.next() for _ in range(3)] == [1, 2, 3]
    assert (tmp_path / "run" / FILE_NAME).read_text() == "3\n"
    again = WeightsVersion(tmp_path / "run")
    assert again.value == 3 and again.next() == 4
    assert WeightsVersion(tmp_path / "other").next() == 1


def test_without_a_run_directory_it_counts_in_memory(tmp_path):
    versions = WeightsVersion(None)
    assert [versions.next() for _ in range(2)] == [1, 2] and not list(tmp_path.iterdir())


@pytest.mark.parametrize("text", ["seven\n", "-2\n"])
def test_a_file_without_a_version_is_refused(tmp_path, text):
    (tmp_path / FILE_NAME).write_text(text)
    with pytest.raises(ValueError, match=FILE_NAME):
        WeightsVersion(tmp_path)
