"""No node outlives the process that launched it, and a graph does not start among nodes it did
not start.

Measured: a test run killed by a timeout left a bringup's replay_server and sevenbot_driver
running (reparented to pid 1) in its ROS domain; the next test session that claimed that
domain received their messages and failed.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.signals import SignalHandlerOptions

from myoe_agent.tools import child_process, launch, record_demos
from myoe_lab import sweep
from myoe_lab.protocol import Protocol

GRAPH_NODES = {"/replay_server", "/learner", "/a0/sim_bridge", "/a0/actor"}
BOOTSTRAPPED = b"_ROS_WHEELS_BOOTSTRAP_COMPLETE=1"  # the venv's re-exec sets it (see the .pth)
PRINT_PDEATHSIG = ("from myoe_agent.tools.child_process import parent_death_signal; "
                   "print('pdeathsig', parent_death_signal(), flush=True)")


# --- processes, from /proc --------------------------------------------------------------------

def _stat(pid: int) -> tuple[str, int, int] | None:
    """(state, ppid, start time) of a process, None if there is none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) "; comm may hold spaces
    return fields[0], int(fields[1]), int(fields[19])


def snapshot(pid: int) -> tuple[int, int]:
    """A process as (pid, start time), so a reused pid is never taken for it."""
    stat = _stat(pid)
    return pid, stat[2] if stat else -1


def alive(proc: tuple[int, int]) -> bool:
    stat = _stat(proc[0])
    return stat is not None and stat[2] == proc[1] and stat[0] != "Z"  # a zombie is dead


def descendants(pid: int) -> set[tuple[int, int]]:
    """Every process below `pid` (children, grandchildren, ...)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _stat(int(entry.name))
            if stat is not None:
                children.setdefault(stat[1], []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.add(snapshot(child))
            todo.append(child)
    return found


def kill_all(procs) -> None:
    for proc in procs:
        if alive(proc):
            try:
                os.kill(proc[0], signal.SIGKILL)
            except ProcessLookupError:
                pass


def wait_dead(procs, timeout: float = 5.0) -> set[tuple[int, int]]:
    """The processes still alive after `timeout` seconds."""
    end = time.monotonic() + timeout
    while any(alive(p) for p in procs) and time.monotonic() < end:
        time.sleep(0.1)
    return {p for p in procs if alive(p)}


def describe(procs) -> str:
    out = []
    for pid, _ in procs:
        try:
            out.append(f"{pid}: " + Path(f"/proc/{pid}/cmdline").read_bytes()
                       .replace(b"\0", b" ").decode(errors="replace")[:200])
        except OSError:
            out.append(f"{pid}: (gone)")
    return "\n".join(out)


def popen(argv: list[str], **kwargs) -> subprocess.Popen:
    """A child of this test that dies with it, should the test process be killed."""
    return subprocess.Popen(argv, preexec_fn=child_process.die_with_parent(),
                            start_new_session=True, **kwargs)


# --- the preexec helper -----------------------------------------------------------------------

# The intermediate process: starts argv[2:] with the helper (from its main thread, or from a
# thread that ends), prints the child's pid, then, on a line on stdin, exits (or its thread
# ends, while the process lives on); "kill" waits to be SIGKILLed. MYOE_FRESH_ENV: the child
# gets no bootstrap guard, so a Python child re-execs itself once, as a node started from a
# shell does.
INTERMEDIATE = """
import os, subprocess, sys, threading, time
from myoe_agent.tools.child_process import die_with_parent
mode, argv = sys.argv[1], sys.argv[2:]
env = dict(os.environ)
if env.pop("MYOE_FRESH_ENV", None):
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
def start():
    child = subprocess.Popen(argv, env=env, preexec_fn=die_with_parent())
    print(child.pid, flush=True)
    sys.stdin.readline()
if mode == "thread":
    worker = threading.Thread(target=start)
    worker.start()
    worker.join()
    print("thread ended", flush=True)
    time.sleep(60)
elif mode == "kill":
    start()
    time.sleep(60)
else:
    start()
"""


@pytest.mark.parametrize("how", ["exit", "kill"])
@pytest.mark.parametrize("child", ["sleep", "python"])
def test_a_child_dies_with_its_parent(how, child):
    fresh = child == "python"
    if fresh and importlib.util.find_spec("ros_wheels_bootstrapper") is None:
        pytest.skip("this environment's Python does not re-exec itself")
    argv = ["sleep", "60"] if child == "sleep" else \
        [sys.executable, "-c", "import time; time.sleep(60)"]
    env = dict(os.environ, MYOE_FRESH_ENV="1") if fresh else None
    parent = popen([sys.executable, "-c", INTERMEDIATE, how, *argv], stdin=subprocess.PIPE,
                   stdout=subprocess.PIPE, text=True, env=env)
    procs = {snapshot(parent.pid)}
    try:
        grandchild = snapshot(int(parent.stdout.readline()))
        procs.add(grandchild)
        assert alive(grandchild)
        if fresh:  # the death signal must survive the bootstrapper's execve
            end = time.monotonic() + 30
            while BOOTSTRAPPED not in Path(f"/proc/{grandchild[0]}/environ").read_bytes():
                assert time.monotonic() < end, "the Python child never re-exec'd itself"
                time.sleep(0.05)
            assert b"time.sleep" in Path(f"/proc/{grandchild[0]}/cmdline").read_bytes()
        if how == "kill":
            parent.kill()
        else:
            parent.stdin.write("\n")
            parent.stdin.flush()
        parent.wait(timeout=10)
        assert not wait_dead({grandchild}), f"survived its parent:\n{describe({grandchild})}"
    finally:
        kill_all(procs)
        parent.kill()
        parent.wait()


def test_a_child_started_from_a_thread_dies_when_that_thread_ends():
    """Why launchers start their nodes from the main thread: the kernel's parent is the
    thread that forked."""
    parent = popen([sys.executable, "-c", INTERMEDIATE, "thread", "sleep", "60"],
                   stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    procs = {snapshot(parent.pid)}
    try:
        grandchild = snapshot(int(parent.stdout.readline()))
        procs.add(grandchild)
        parent.stdin.write("\n")
        parent.stdin.flush()
        assert parent.stdout.readline().strip() == "thread ended"
        assert not wait_dead({grandchild}), "the child outlived the thread that started it"
        assert parent.poll() is None, "while the process that started it lives on"
    finally:
        kill_all(procs)
        parent.kill()
        parent.wait()


def test_the_helper_sets_the_signal_and_catches_a_parent_gone_before_it():
    done = subprocess.run([sys.executable, "-c", PRINT_PDEATHSIG], capture_output=True,
                          text=True, timeout=60, preexec_fn=child_process.die_with_parent())
    assert done.stdout.split() == ["pdeathsig", str(int(signal.SIGKILL))], done.stderr
    # the parent the child expects is not its parent: it is gone already, the child exits
    start = time.monotonic()
    gone = subprocess.run(["sleep", "60"], timeout=30,
                          preexec_fn=functools.partial(child_process.preexec, os.getpid() + 1))
    assert gone.returncode == 1 and time.monotonic() - start < 10


def test_every_launcher_starts_its_children_with_the_helper(tmp_path, monkeypatch):
    # launch.Graph (check off here; see the refusal test below)
    def no_check(**_):
        raise AssertionError("check_domain=False still looked at the domain")

    monkeypatch.setattr(launch, "foreign_nodes", no_check)
    graph = launch.Graph(small_config(tmp_path), tmp_path / "logs", check_domain=False)
    graph.nodes = graph.nodes[:1]
    graph.nodes[0].argv = [sys.executable, "-c", PRINT_PDEATHSIG]
    graph.start()
    try:
        assert graph.nodes[0].process.wait(timeout=60) == 0
    finally:
        graph.stop(grace_s=1.0)
    assert f"pdeathsig {int(signal.SIGKILL)}" in graph.nodes[0].log_path.read_text()

    # sweep's evaluate
    monkeypatch.setattr(sweep, "evaluate_argv", lambda _p: [sys.executable, "-c",
                                                            PRINT_PDEATHSIG])
    lines: list[str] = []
    protocol = Protocol(env_steps=1, run_dir=str(tmp_path / "cell"))
    assert sweep.run_subprocess(protocol, lines.append) == 0
    assert f"pdeathsig {int(signal.SIGKILL)}" in lines

    # record_demos' nodes
    seen = {}
    monkeypatch.setattr(record_demos.subprocess, "Popen",
                        lambda cmd, **kwargs: seen.update(kwargs))
    record_demos.ros_process("myoe_sim_bridge", "sim_bridge", "/ns", [])
    assert seen["preexec_fn"].func is child_process.preexec
    assert seen["preexec_fn"].args[0] == os.getpid()


# --- a whole bringup --------------------------------------------------------------------------

def small_config(tmp_path: Path) -> dict:
    """test_bringup's graph without demonstrations: the point mass and the tiny preset."""
    return {
        "run_dir": str(tmp_path / "run"), "num_actors": 1,
        # the train ratio: the replay server's samples_per_insert follows it
        "agent": {"preset": "tiny", "config_overrides": '{"runtime.train_ratio": 8.0}'},
        "robot": {"parameters": {"robot": "pointmass", "task": "reach", "seed": 0,
                                 "max_episode_steps": 40}},
        "replay_server": {"parameters": {"demo_paths": [], "min_size_to_sample": 64}},
        "learner": {"parameters": {"log_every_s": 1.0, "checkpoint_every_s": 3600.0,
                                   "tensorboard": False}},
    }


def write_config(tmp_path: Path) -> Path:
    path = tmp_path / "bringup.yaml"
    path.write_text(yaml.safe_dump(small_config(tmp_path)))
    return path


def bringup_argv(config: Path, logs: Path) -> list[str]:
    return [sys.executable, "-m", "myoe_agent.tools.bringup", "--config", str(config),
            "--log-dir", str(logs)]


@pytest.mark.slow
def test_a_killed_bringup_leaves_no_node_behind(tmp_path):
    out = tmp_path / "bringup.out"
    with open(out, "w") as stdout:
        bringup = popen(bringup_argv(write_config(tmp_path), tmp_path / "logs"), stdout=stdout,
                        stderr=subprocess.STDOUT)
    procs = set()
    try:
        end = time.monotonic() + 240
        while not GRAPH_NODES <= set(launch.foreign_nodes(wait_s=1.0)):
            assert bringup.poll() is None, f"bringup ended:\n{out.read_text()}"
            assert time.monotonic() < end, f"the graph's nodes never came up:\n{out.read_text()}"
        procs = descendants(bringup.pid)
        assert len(procs) >= len(GRAPH_NODES), describe(procs)
        bringup.send_signal(signal.SIGKILL)
        bringup.wait(timeout=10)
        survivors = wait_dead(procs)
        assert not survivors, f"outlived the killed bringup:\n{describe(survivors)}"
        heard = GRAPH_NODES & set(launch.foreign_nodes())
        assert not heard, f"the next session in this domain would still hear {heard}"
    finally:
        procs |= descendants(bringup.pid)
        bringup.kill()
        bringup.wait()
        kill_all(procs)


# --- nodes already in the domain --------------------------------------------------------------

TALKER = """
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("foreign_talker")
publisher = node.create_publisher(String, "chatter", 10)
node.create_timer(0.5, lambda: publisher.publish(String(data="hello")))
rclpy.spin(node)
"""


@pytest.fixture
def foreign_talker():
    """A plain rclpy node in this session's domain, in a process of its own, as a leftover of
    an earlier run would be. (One in this process would not count: a graph's launcher runs
    nodes of its own beside the graph, evaluate's listener or a test's watcher.)"""
    talker = popen([sys.executable, "-c", TALKER])
    try:
        end = time.monotonic() + 60
        while "/foreign_talker" not in launch.foreign_nodes(wait_s=0.5):
            assert talker.poll() is None and time.monotonic() < end, "the talker never came up"
        yield talker
    finally:
        talker.kill()
        talker.wait()


def test_a_graph_refuses_to_start_among_nodes_it_did_not_start(foreign_talker, tmp_path):
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    watcher = rclpy.create_node("local_watcher", context=context)  # this process's: allowed
    graph = launch.Graph(small_config(tmp_path), tmp_path / "logs")
    before = descendants(os.getpid())
    try:
        with pytest.raises(launch.ForeignNodesError) as refused:
            graph.start()
    finally:
        started = descendants(os.getpid()) - before
        kill_all(started)
        graph.stop(grace_s=1.0)
        watcher.destroy_node()
        rclpy.try_shutdown(context=context)
    message = str(refused.value)
    assert refused.value.nodes == ["/foreign_talker"], message
    assert f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}" in message
    assert "another ROS_DOMAIN_ID" in message
    assert all(node.process is None for node in graph.nodes) and not started
    assert not (tmp_path / "logs").exists()

    # the command line: a message naming the node, exit 2, no traceback and no graph
    config = write_config(tmp_path)
    done = subprocess.run(bringup_argv(config, tmp_path / "cli_logs"), capture_output=True,
                          text=True, timeout=180, preexec_fn=child_process.die_with_parent())
    assert done.returncode == 2, done.stdout + done.stderr
    assert "/foreign_talker" in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert not (tmp_path / "cli_logs").exists()


CHECKER = """
import rclpy
rclpy.init()
checker = rclpy.create_node("myoe_domain_check_424242")  # another process's domain check
talker = rclpy.create_node("other_talker")
rclpy.spin(talker)
"""


def test_another_processs_domain_check_is_not_a_foreign_node():
    """A test polling the domain while a bringup starts: the bringup must not refuse because
    of the poller's check node, and must still see a real node of the same process."""
    proc = popen([sys.executable, "-c", CHECKER])
    try:
        end, seen = time.monotonic() + 60, []
        while "/other_talker" not in seen:
            assert proc.poll() is None and time.monotonic() < end, "the checker never came up"
            seen = launch.foreign_nodes(wait_s=0.5)
        assert not [n for n in seen if "myoe_domain_check" in n], seen
    finally:
        proc.kill()
        proc.wait()
