"""How every hydro-nav node process starts and stops (the ros2 demos' pattern).

``run_node`` initialises rclpy (its default handlers turn SIGINT and SIGTERM into a context
shutdown), spins the node on a ``SingleThreadedExecutor`` and always destroys it and shuts
down cleanly; the process exits 0 on a signal and ``node.exit_code`` otherwise.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node after ``rclpy.init(args)``, spin it until shutdown, return the exit code.

    A node ends its own run by setting ``self.exit_code`` and calling
    ``rclpy.try_shutdown(context=self.context)`` (or raising SystemExit in a callback).
    """
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    code = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as stop:
        if isinstance(stop.code, str):
            print(stop.code, file=sys.stderr)
            code = 1
        else:
            code = int(stop.code or 0)
    finally:
        if node is not None:
            code = code or int(getattr(node, 'exit_code', 0))
            node.destroy_node()
        rclpy.try_shutdown()
    return code
