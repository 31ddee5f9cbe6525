"""success_key: key presses become task_success messages, and the driver ends its episode on
one."""

import pytest
from std_msgs.msg import Bool

from myoe_px100_driver.success_key import SuccessKeyNode, key_to_signal


@pytest.mark.parametrize("key, signal", [("s", True), ("S", True), (" ", True), ("\n", True),
                                         ("f", False), ("F", False), ("q", "quit"),
                                         ("\x03", "quit"), ("x", None), ("1", None)])
def test_keys(key, signal):
    assert key_to_signal(key) == signal


def test_presses_are_published(ros):
    node = ros.add(SuccessKeyNode(context=ros.context))
    received = []
    ros.node("driver").create_subscription(Bool, "task_success", received.append, 10)
    ros.spin_until(lambda: node.pub_success.get_subscription_count() > 0, 10, "a subscriber")
    for key in "xsfq":
        node.press(key)
    ros.spin_until(lambda: len(received) == 2, 5, "two messages")
    assert [m.data for m in received] == [True, False] and node.finished.done()
