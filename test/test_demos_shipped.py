"""The demonstrations shipped in bags/: valid rosbag2 metadata, five complete successful expert
episodes each, state plus one 64x64 camera, as bags/README.md lists them, with every MCAP CRC
set (a damaged copy is caught)."""

import os
from pathlib import Path

import pytest
from test_bag_roundtrip import check_rosbag2_metadata

from myoe_agent.bags import converter

ROOT = Path(os.environ.get("MYOE_ROOT", Path(__file__).resolve().parents[1]))
SHIPPED = [("metaworld", "button-press-v3"), ("metaworld", "drawer-open-v3"),
           ("metaworld", "window-close-v3"), ("metaworld", "reach-v3"), ("robosuite", "Lift"),
           ("kitchen", "microwave")]


@pytest.mark.parametrize(("robot", "task"), SHIPPED)
def test_shipped_bag_holds_five_successful_demos(robot, task):
    bag = ROOT / "bags" / robot / task
    check_rosbag2_metadata(bag)
    report = converter.read_episodes(bag, progress=False)
    assert report.truncated == [] and report.warnings == []
    assert (report.spec.robot, report.spec.task) == (robot, task)
    assert len(report.episodes) == 5
    for converted in report.episodes:
        episode = converted.episode
        assert episode["success"].any() and episode["is_last"][-1]
        assert episode["is_expert"].all() and episode["rho"][1:].min() == 1.0
        (camera,) = report.spec.camera_names
        assert episode[f"image/{camera}"].shape[1:] == (64, 64, 3)
        assert episode["state"].shape[1] == report.spec.state_dim


def test_shipped_bags_carry_their_crcs():
    from mcap.records import Chunk, DataEnd
    from mcap.stream_reader import StreamReader

    for path in sorted((ROOT / "bags").rglob("*.mcap")):
        with open(path, "rb") as f:
            records = list(StreamReader(f, emit_chunks=True, validate_crcs=True).records)
        assert all(r.uncompressed_crc for r in records if isinstance(r, Chunk)), path
        assert all(r.data_section_crc for r in records if isinstance(r, DataEnd)), path


def test_shipped_bags_stay_small():
    size = sum(f.stat().st_size for f in (ROOT / "bags").rglob("*.mcap"))
    assert size < 20e6, f"bags/ holds {size / 1e6:.1f} MB of MCAP files"
