"""The samples-per-insert limiter: minimum size, the ratio with its error buffer, no ratio."""

import pytest

from myoe_agent.core.replay.rate_limiter import SampleToInsertRatio


def test_nothing_is_sampled_below_the_minimum_size():
    limiter = SampleToInsertRatio(samples_per_insert=32, min_size_to_sample=100, error_buffer=1e9)
    limiter.insert(1000)
    assert "sampling starts at 100" in limiter.check(table_size=99, steps=1)
    assert limiter.check(table_size=100, steps=1) == ""


@pytest.mark.parametrize("spi,buffer", [(32, 0), (32, 512), (4, 100), (0.5, 10)])
def test_sampled_steps_never_exceed_the_ratio_plus_the_buffer(spi, buffer):
    limiter = SampleToInsertRatio(spi, min_size_to_sample=1, error_buffer=buffer)
    batch = 64
    for inserted in range(1, 400):
        limiter.insert(1)
        while not limiter.check(table_size=inserted, steps=batch):
            limiter.sample(batch)
        assert limiter.sampled <= spi * limiter.inserted + buffer
        assert limiter.sampled + batch > spi * limiter.inserted + buffer  # held exactly there
    assert limiter.sampled == pytest.approx(spi * limiter.inserted, abs=buffer + batch)


def test_the_reason_names_the_counts():
    limiter = SampleToInsertRatio(samples_per_insert=2, min_size_to_sample=1, error_buffer=0)
    limiter.insert(10)
    assert limiter.check(10, 20) == ""
    limiter.sample(20)
    reason = limiter.check(10, 1)
    assert "rate limited" in reason and "20 steps sampled for 10 inserted" in reason
    assert limiter.allowance() == 0


def test_zero_samples_per_insert_means_no_ratio():
    limiter = SampleToInsertRatio(samples_per_insert=0, min_size_to_sample=5, error_buffer=0)
    assert limiter.check(5, 10 ** 9) == "" and limiter.allowance() == float("inf")


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="samples_per_insert"):
        SampleToInsertRatio(-1, 1, 0)
    with pytest.raises(ValueError, match="min_size_to_sample"):
        SampleToInsertRatio(1, 0, 0)
    with pytest.raises(ValueError, match="error_buffer"):
        SampleToInsertRatio(1, 1, -5)
