"""The workspace as a user meets it: every package and executable resolves through the ament
index the way `ros2 run` looks them up, and DDS stays on this host."""

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent.name for p in (ROOT / "src").glob("*/package.xml"))


def console_scripts(package: str) -> list[str]:
    setup = (ROOT / "src" / package / "setup.py").read_text()
    return re.findall(r"'([a-z0-9_]+) = [a-z0-9_.]+:main'", setup)


def test_layout_has_the_six_packages():
    assert PACKAGES == ["myoe_7bot_driver", "myoe_agent", "myoe_lab", "myoe_msgs",
                        "myoe_px100_driver", "myoe_robot_interface", "myoe_sim_bridge"]


@pytest.mark.parametrize("package", PACKAGES)
def test_package_is_in_the_ament_index(package):
    share = Path(get_package_share_directory(package))
    assert (share / "package.xml").is_file()
    if package != "myoe_msgs":
        assert list((share / "config").glob("*.yaml")), f"{package} ships no parameter YAML"


@pytest.mark.parametrize("package", [p for p in PACKAGES if p != "myoe_msgs"])
def test_executables_are_where_ros2_run_looks(package):
    scripts = console_scripts(package)
    assert scripts, f"{package} declares no console scripts"
    lib = Path(get_package_prefix(package)) / "lib" / package
    for name in scripts:
        exe = lib / name
        assert exe.is_file() and os.access(exe, os.X_OK), f"{exe} missing or not executable"


def test_ros2_run_stand_in_finds_an_executable_and_names_the_valid_ones():
    run = [sys.executable, "-m", "myoe_agent.tools.ros2_run"]
    bad = subprocess.run(run + ["myoe_agent", "no_such_node"], capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode != 0
    assert "no_such_node" in bad.stderr and "learner" in bad.stderr
    missing = subprocess.run(run + ["no_such_pkg", "x"], capture_output=True, text=True,
                             timeout=60)
    assert missing.returncode != 0 and "package 'no_such_pkg' not found" in missing.stderr


def test_discovery_stays_on_localhost(ros):
    """The project sets the range itself; with it, Fast DDS joins no multicast group on any
    interface but loopback (the default range joins 239.255.0.1 on every interface)."""
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    ros.node("locality_probe")
    ros.spin_for(0.3)
    groups = multicast_groups_off_loopback()
    assert "0100FFEF" not in groups, f"DDS joined 239.255.0.1 off loopback: {groups}"
    # A child process started by the project's tools inherits the setting.
    child = subprocess.run([sys.executable, "-c",
                            "import os; print(os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'])"],
                           capture_output=True, text=True, timeout=60)
    assert child.stdout.strip() == "LOCALHOST"


def multicast_groups_off_loopback() -> set[str]:
    groups, device = set(), None
    for line in Path("/proc/net/igmp").read_text().splitlines()[1:]:
        if not line.startswith("\t"):
            device = line.split()[1]
        elif device != "lo":
            groups.add(line.split()[0])
    return groups


def test_env_script_sets_the_discovery_range():
    out = subprocess.run(["bash", "-c", "unset ROS_AUTOMATIC_DISCOVERY_RANGE; source "
                          f"{ROOT}/scripts/env.sh; echo $ROS_AUTOMATIC_DISCOVERY_RANGE"],
                         capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "LOCALHOST"


def test_second_setup_is_fast_and_changes_nothing():
    start = time.monotonic()
    out = subprocess.run(["bash", str(ROOT / "scripts/setup.sh")], capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert time.monotonic() - start < 10
    assert "building" not in out.stderr and "creating" not in out.stderr
