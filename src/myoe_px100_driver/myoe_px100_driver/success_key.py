"""success_key: a terminal helper for the person who judges block picking. Each key press
publishes the episode's success on `task_success` (std_msgs/Bool), which px100_driver turns into
the observation's success (and the episode's end).

  s, space, enter   success (the block is picked)      f   not (yet) a success
  q                 quit
  ./myoe run myoe_px100_driver success_key             (run it in the driver's namespace)
"""

from __future__ import annotations

import sys
import termios
import threading
import tty

from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import Bool

from myoe_robot_interface import qos
from myoe_robot_interface.run_node import run_node

SUCCESS_KEYS, FAILURE_KEYS, QUIT_KEYS = ("s", " ", "\r", "\n"), ("f",), ("q", "\x03", "\x04")


def key_to_signal(key: str) -> bool | str | None:
    """True/False for a success/failure key, "quit" for a quit key, None for anything else."""
    if key in SUCCESS_KEYS or key == "S":
        return True
    if key.lower() in FAILURE_KEYS:
        return False
    if key.lower() in QUIT_KEYS:
        return "quit"
    return None


class SuccessKeyNode(Node):
    """Publishes key presses as task success; `press(key)` is what the keyboard thread calls."""

    def __init__(self, **kwargs) -> None:
        super().__init__("success_key", **kwargs)
        self.pub_success = self.create_publisher(Bool, "task_success", qos.STEPS)
        self.finished = Future()  # done on a quit key, or at the end of piped input

    def press(self, key: str) -> bool | str | None:
        signal = key_to_signal(key)
        if signal == "quit":
            self.stop()
        elif signal is not None:
            self.pub_success.publish(Bool(data=signal))
            self.get_logger().info("success" if signal else "not a success")
        return signal

    def stop(self) -> None:
        if not self.finished.done():
            self.finished.set_result(True)


def _read_keys(node: SuccessKeyNode) -> None:
    """Feed keys to the node: one at a time from a terminal, line by line from a pipe."""
    stream = sys.stdin
    if not stream.isatty():
        for line in stream:
            node.press(line.strip()[:1] or "\n")
            if node.finished.done():
                return
        node.stop()
        return
    saved = termios.tcgetattr(stream)
    try:
        tty.setcbreak(stream)
        while not node.finished.done():
            node.press(stream.read(1))
    finally:
        termios.tcsetattr(stream, termios.TCSADRAIN, saved)


def _start() -> SuccessKeyNode:
    node = SuccessKeyNode()
    print("success_key: s/space/enter = success, f = not a success, q = quit", flush=True)
    threading.Thread(target=_read_keys, args=(node,), daemon=True).start()
    return node


def main(args=None) -> int:
    return run_node(_start, name="success_key", until=lambda node: node.finished, args=args)


if __name__ == "__main__":
    sys.exit(main())
