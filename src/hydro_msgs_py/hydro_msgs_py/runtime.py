"""How every hydro-nav node process starts and stops (the ros2 demos' pattern).

``run_node`` initialises rclpy (its default handlers turn SIGINT and SIGTERM into a context
shutdown), spins the node on a ``SingleThreadedExecutor`` and always destroys it and shuts
down cleanly; the process exits 0 on a signal and ``node.exit_code`` otherwise. A node
that must say something before it goes (the policy's zero velocity) passes ``last_words``.
The middleware's teardown (destroying the node, shutting the context down, the
interpreter's exit) is given ``TEARDOWN_S`` s: Fast DDS has been seen to hang there, under
load, after a node's work was done; past that the process says so and exits with its code.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

WAKE_S = 0.1  # how often a spin with its own signal handlers lets them run (s)
TEARDOWN_S = 20.0  # the most the middleware's teardown may take before the process exits (s)


def run_node(make_node: Callable[[], Node], args: list[str] | None = None,
             last_words: Callable[[Node], None] | None = None) -> int:
    """Create the node after ``rclpy.init(args)``, spin it until shutdown, return the exit code.

    A node ends its own run by setting ``self.exit_code`` and calling
    ``rclpy.try_shutdown(context=self.context)`` (or raising SystemExit in a callback).
    With ``last_words`` (a robot must hear a stop), SIGINT and SIGTERM are Python's instead of
    rclpy's (whose handlers shut the context down before the node could publish): a signal
    only marks the stop (raising inside a callback would surface from rclpy's message
    conversion as another error), the spin wakes every ``WAKE_S`` to see it, and
    ``last_words(node)`` is called on every exit it can catch (a signal, an exception, the
    node's own shutdown) while the context is up.
    """
    own_signals = last_words is not None
    rclpy.init(args=sys.argv if args is None else args,
               signal_handler_options=(SignalHandlerOptions.NO if own_signals
                                       else SignalHandlerOptions.ALL))
    stop = threading.Event()
    if own_signals:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, lambda _signum, _frame: stop.set())
    node = None
    code = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        if own_signals:
            while rclpy.ok(context=node.context) and not stop.is_set():
                executor.spin_once(timeout_sec=WAKE_S)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        # a signal's shutdown can invalidate the context while the executor builds its wait
        # set (a race of rclpy's own handler): that is the shutdown, anything else is an error
        if node is None or node.context.ok():
            raise
    except SystemExit as end:
        if isinstance(end.code, str):
            print(end.code, file=sys.stderr)
            code = 1
        else:
            code = int(end.code or 0)
    finally:
        if node is not None:
            code = code or int(getattr(node, 'exit_code', 0))
            if own_signals and node.context.ok():
                last_words(node)
        guard_teardown(code)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def guard_teardown(code: int, seconds: float = TEARDOWN_S) -> None:
    """Exit the process with ``code`` if it is still running ``seconds`` s from now (a daemon
    thread: a process that ends first ends it too). Called when a node's work is done and
    only the middleware's teardown is left."""
    def give_up() -> None:
        print(f'teardown did not finish in {seconds:g} s (the middleware hung): exiting with '
              f'code {code}', file=sys.stderr, flush=True)
        os._exit(code)

    timer = threading.Timer(seconds, give_up)
    timer.daemon = True
    timer.start()


def check(ok: bool, who: str, message: str) -> None:
    """End the node's start-up with ``who: message`` (exit code 1) unless ``ok``."""
    if not ok:
        raise SystemExit(f'{who}: {message}')


def declare(node: Node, who: str, name: str, default: object, description: str,
            dynamic: bool = False) -> object:
    """Declare a parameter with a descriptor and return its value. A float parameter also
    accepts an integer value (density:=1), a ``dynamic`` one any type; a value of the wrong
    type ends the start-up with a message naming the parameter (no traceback)."""
    is_float = isinstance(default, float)
    try:
        value = node.declare_parameter(
            name, default, ParameterDescriptor(description=description,
                                               dynamic_typing=is_float or dynamic)).value
    except InvalidParameterTypeException as err:
        raise SystemExit(f'{who}: parameter {name}: {err} ({description})') from None
    if is_float:
        check(isinstance(value, int | float) and not isinstance(value, bool), who,
              f'{name} must be a number, got {value!r}')
        return float(value)
    return value
