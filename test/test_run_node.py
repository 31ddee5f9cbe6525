"""run_node, the one main() of every node: its exit status and what it prints, in a process of
its own each (it owns rclpy's default context and the signals)."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap

import pytest

# A node that ends by itself (end="timer": its `finished` future completes after three timer
# ticks) or runs until a signal (end="signal"); it says "spinning" at its first tick, and its
# destroy_node may record a `failure` (as a node's own threads may report one on the way out)
# and says it ran.
SCRIPT = textwrap.dedent("""
    import sys
    from rclpy.node import Node
    from rclpy.task import Future
    from myoe_robot_interface.run_node import run_node

    end, fail_on_destroy, raise_at_start = sys.argv[1], sys.argv[2] == "1", sys.argv[3] == "1"

    class Demo(Node):
        def __init__(self):
            super().__init__("demo")
            if raise_at_start:
                raise ValueError("bad parameter x")
            self.finished, self.failure, self.ticks = Future(), "", 0
            self.create_timer(0.05, self.tick)

        def tick(self):
            self.ticks += 1
            if self.ticks == 1:
                print("spinning", flush=True)
            if end == "timer" and self.ticks == 3:
                self.finished.set_result(True)

        def destroy_node(self):
            print("destroyed", flush=True)
            if fail_on_destroy:
                self.failure = "the last checkpoint failed"
            super().destroy_node()

    sys.exit(run_node(Demo, name="demo", until=lambda node: node.finished,
                      failure=lambda node: node.failure, errors=(ValueError,)))
""")


def run(end: str, fail_on_destroy: bool = False, raise_at_start: bool = False,
        interrupt: signal.Signals | None = None) -> tuple[int, str, str]:
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, end, str(int(fail_on_destroy)), str(int(raise_at_start))],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if interrupt is not None:
            assert proc.stdout.readline() == "spinning\n"
            proc.send_signal(interrupt)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:  # every process a test starts ends with it
            proc.kill()
            proc.communicate()
    return proc.returncode, out, err


def test_a_node_that_finishes_exits_0_after_destroy():
    code, out, err = run("timer")
    assert (code, out.split()) == (0, ["spinning", "destroyed"]), err


def test_a_failure_recorded_while_destroying_counts_and_is_printed():
    code, out, err = run("timer", fail_on_destroy=True)
    assert code == 1 and "destroyed" in out
    assert err.strip().endswith("demo: the last checkpoint failed")


@pytest.mark.parametrize("interrupt", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_or_sigterm_while_spinning_exits_0_after_destroy(interrupt):
    code, out, err = run("signal", interrupt=interrupt)  # after "spinning"
    assert (code, out.split()) == (0, ["destroyed"]), err
    assert "Traceback" not in err


def test_an_expected_start_up_error_exits_1_with_one_line_and_no_traceback():
    code, out, err = run("timer", raise_at_start=True)
    assert code == 1 and out == ""
    assert err.strip() == "demo: bad parameter x"
