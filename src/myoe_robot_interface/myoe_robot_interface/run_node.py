"""The one `main()` of every node: init, build, spin, destroy, shut down, and the exit status.

  def main(args=None) -> int:
      return run_node(ActorNode, name="actor", until=lambda node: node.finished,
                      failure=lambda node: node.failure, args=args)

Exit status 0: the node ran until Ctrl-C or SIGTERM (KeyboardInterrupt, or
ExternalShutdownException when the signal shut the context down first, at whatever point of
the start-up or the spin it came), or until its `until` future completed, without a failure.
Status 1, with "<name>: <why>" on stderr:
  - one of `errors` was raised while building or spinning the node (bad parameters, a missing
    device: the errors a node expects at start-up; anything else keeps its traceback);
  - `failure(node)` is not empty. It is read after `destroy_node()`, because destroying a node
    ends its own threads (a learner's training, its final checkpoint), and a failure they
    record on the way out counts too.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from myoe_robot_interface.spin import spin


def run_node[N: Node](factory: Callable[[], N], *, name: str,
                     executor: Callable[[], Executor] = SingleThreadedExecutor,
                     until: Callable[[N], Future] | None = None,
                     failure: Callable[[N], str | None] | None = None,
                     errors: tuple[type[BaseException], ...] = (),
                     args: list[str] | None = None) -> int:
    """Run the node `factory()` builds on `executor()` until shutdown, or until the future
    `until(node)` is done; return the exit status (see the module docstring)."""
    rclpy.init(args=args)
    node: N | None = None
    status = 0
    try:
        node = factory()
        spinner = executor()
        spinner.add_node(node)
        spin(spinner, until(node) if until is not None else None)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as err:
        status = _fail(name, err)
    except Exception:
        if rclpy.ok():
            raise
        # a signal shut the context down while the node was being built or added (rclpy then
        # raises from wherever it was): a normal stop, as one that reaches the spin
    finally:
        if node is not None:
            node.destroy_node()
            why = failure(node) if failure is not None else None
            if why:
                status = _fail(name, why)
        rclpy.try_shutdown()
    return status


def _fail(name: str, why: object) -> int:
    print(f"{name}: {why}", file=sys.stderr, flush=True)
    return 1
