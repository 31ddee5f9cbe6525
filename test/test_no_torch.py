"""The robot side runs without the learning package: on a robot computer that has neither torch
nor myoe_agent, the drivers (myoe_px100_driver, myoe_7bot_driver), myoe_robot_interface and the
drivers' tests work. Each check runs in a fresh interpreter in which a meta-path finder makes
`torch` and `myoe_agent` (and their submodules) unimportable."""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCKED = ("torch", "myoe_agent")

BLOCKER = textwrap.dedent(f"""
    import importlib.abc, sys

    class Blocked(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {BLOCKED!r}:
                raise ModuleNotFoundError(f"No module named {{name!r}} (blocked)", name=name)
            return None

    sys.meta_path.insert(0, Blocked())
""")

# The drivers' tests: serial protocols, emulators, driver nodes, safety layer, camera.
DRIVER_TESTS = ["test_px100_arm.py", "test_px100_driver.py", "test_px100_failures.py",
                "test_px100_success_key.py", "test_7bot_driver.py", "test_7bot_protocol.py",
                "test_dynamixel_bus.py", "test_dynamixel_protocol.py", "test_safety.py",
                "test_camera.py"]
# ... of which these need the agent (an actor against the driver), so they skip here.
NEED_THE_AGENT = 1


def run_blocked(code: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", BLOCKER + textwrap.dedent(code)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def test_the_blocker_blocks():
    probe = run_blocked("""
        for name in ("torch", "torch.nn", "myoe_agent.core"):
            try:
                __import__(name)
            except ImportError:
                continue
            raise SystemExit(f"{name} imported")
    """, timeout=60)
    assert probe.returncode == 0, probe.stderr


def test_the_robot_packages_import_without_torch_or_the_agent():
    probe = run_blocked("""
        import importlib, pkgutil, sys
        for package in ("myoe_robot_interface", "myoe_px100_driver", "myoe_7bot_driver"):
            root = importlib.import_module(package)
            for info in pkgutil.walk_packages(root.__path__, package + "."):
                importlib.import_module(info.name)
        importlib.import_module("myoe_sim_bridge.sim_bridge_node")
        importlib.import_module("myoe_sim_bridge.expert_node")
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("torch", "myoe_agent"))
        print("loaded:", loaded)
    """, timeout=120)
    assert probe.returncode == 0, probe.stderr
    assert "loaded: []" in probe.stdout


def test_the_robot_contract_needs_no_rclpy():
    """core/ (no rclpy) imports the spec and the env API from myoe_robot_interface."""
    probe = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import sys
        import myoe_robot_interface.env_api, myoe_robot_interface.spec
        print("rclpy" in sys.modules)
    """)], capture_output=True, text=True, timeout=60)
    assert (probe.returncode, probe.stdout.strip()) == (0, "False"), probe.stderr


@pytest.mark.slow
def test_the_drivers_tests_pass_without_torch_or_the_agent():
    args = [f"test/{name}" for name in DRIVER_TESTS] + ["-q", "-p", "no:cacheprovider"]
    run = run_blocked(f"""
        import sys
        import pytest
        sys.exit(pytest.main({args!r}))
    """, timeout=1200)
    summary = run.stdout.strip().splitlines()[-1]
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert re.fullmatch(rf"\d+ passed, {NEED_THE_AGENT} skipped in .*", summary), summary
    assert int(summary.split()[0]) >= 90, summary  # they all ran: 102 when written
