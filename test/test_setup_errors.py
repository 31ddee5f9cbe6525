"""A bad environment gives a clear message, not a traceback."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def run_setup(root: Path, **env) -> subprocess.CompletedProcess:
    full = dict(os.environ)
    full.update(env)
    return subprocess.run(["bash", str(root / "scripts/setup.sh")], capture_output=True,
                          text=True, env=full, timeout=600)


def copy_workspace(dest: Path) -> Path:
    for part in ("scripts", "requirements", "src"):
        shutil.copytree(ROOT / part, dest / part, ignore=shutil.ignore_patterns("__pycache__"))
    return dest


def test_missing_python_312_says_what_to_install(tmp_path):
    out = run_setup(ROOT, MYOE_PYTHON=str(tmp_path / "python3.12"))
    assert out.returncode != 0
    assert "not a working Python 3.12" in out.stderr
    assert "Traceback" not in out.stderr


def test_no_path_to_python_312_lists_the_ways_to_get_it(tmp_path):
    path = ":".join(p for p in os.environ["PATH"].split(":") if "pyenv" not in p and
                    ".venv" not in p and "venv-" not in p)
    fake = tmp_path / "bin"
    fake.mkdir()
    out = subprocess.run(["bash", "-c", f"source {ROOT}/scripts/find_python.sh; "
                          "myoe_find_python312"], capture_output=True, text=True,
                         env={"PATH": f"{fake}:{path}", "HOME": str(tmp_path)}, timeout=60)
    if out.returncode == 0:
        pytest.skip(f"this machine has a system Python 3.12 at {out.stdout.strip()}")
    assert "Python 3.12 (ROS 2 Jazzy's own) was not found" in out.stderr
    assert "apt-get install python3.12" in out.stderr


def test_no_package_index_is_reported_as_a_network_problem(tmp_path):
    out = run_setup(ROOT, MYOE_CACHE=str(tmp_path / "cache"),
                    PIP_INDEX_URL="http://127.0.0.1:9/simple", PIP_FIND_LINKS="",
                    PIP_NO_CACHE_DIR="1", PIP_DEFAULT_TIMEOUT="5")
    assert out.returncode != 0
    assert "could not download packages from the Python package index" in out.stderr
    assert "Traceback" not in out.stderr
    # Nothing half-installed is taken for done: the next run starts the venv again.
    assert not list((tmp_path / "cache").glob("venv-*/.myoe-complete"))


def test_failing_interface_build_names_the_cmake_log(tmp_path):
    ws = copy_workspace(tmp_path / "ws")
    (ws / "src/myoe_msgs/msg/Action.msg").write_text("not_a_type values\n")
    (ws / ".venv").symlink_to(os.readlink(ROOT / ".venv"))
    out = run_setup(ws)
    assert out.returncode != 0
    assert "colcon build of myoe_msgs failed" in out.stderr
    log = ws / "log/latest_build/myoe_msgs/stdout_stderr.log"
    assert str(log) in out.stderr and log.is_file()
    assert not (ws / "install/.myoe-build").exists()
