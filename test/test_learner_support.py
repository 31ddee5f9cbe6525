"""Pieces the learner and actor stand on: weights on the wire, checkpoints, metric logs."""

import csv

import pytest
import torch

from myoe_agent.core.data.checkpoint_dir import CheckpointDir
from myoe_agent.core.runtime import weights_codec
from myoe_agent.core.runtime.metrics_log import MetricsLog, RateMeter, format_duration


def test_weights_round_trip_and_refusals():
    tensors = {"policy.w": torch.randn(3, 4), "policy.b": torch.zeros(4)}
    payload, digest = weights_codec.encode(tensors)
    back = weights_codec.decode(payload, digest)
    assert set(back) == set(tensors) and torch.equal(back["policy.w"], tensors["policy.w"])
    damaged = bytearray(payload)
    damaged[-1] ^= 0xFF
    with pytest.raises(weights_codec.WeightsError, match="checksum mismatch"):
        weights_codec.decode(bytes(damaged), digest)
    with pytest.raises(weights_codec.WeightsError, match="format 'pickle'"):
        weights_codec.decode(payload, digest, "pickle")
    junk = b"\x01" * 32
    with pytest.raises(weights_codec.WeightsError, match="not valid safetensors"):
        weights_codec.decode(junk, weights_codec.checksum(junk))


def test_checkpoint_dir_keeps_the_last_k_and_points_at_the_latest(tmp_path):
    ckpts = CheckpointDir(tmp_path / "c", keep=2)
    assert ckpts.latest() is None
    for step in (10, 20, 30):
        path = ckpts.next_path(step)
        path.mkdir()
        ckpts.commit(path)
    assert ckpts.latest().name == "ckpt-000000030"
    assert sorted(p.name for p in (tmp_path / "c").glob("ckpt-*")) == [
        "ckpt-000000020", "ckpt-000000030"]
    # A checkpoint written but never committed is not taken for the latest.
    ckpts.next_path(40).mkdir()
    assert ckpts.latest().name == "ckpt-000000030"


def test_metrics_log_appends_across_restarts(tmp_path):
    log = MetricsLog(tmp_path, tensorboard=False)
    log.write(1, {"loss": 1.0})
    log.close()
    log = MetricsLog(tmp_path, tensorboard=False)
    log.write(2, {"loss": 0.5, "new_key": 3.0})
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert [r["step"] for r in rows] == ["1", "2"] and rows[1]["loss"] == "0.5"


def test_rate_and_duration():
    meter = RateMeter(window_s=100)
    meter.update(0, now=0.0)
    assert meter.update(50, now=10.0) == pytest.approx(5.0)
    assert format_duration(3725) == "1:02:05" and format_duration(65) == "01:05"
    assert format_duration(float("inf")) == "--:--"
