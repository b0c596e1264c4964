"""What every node of the package shares: start-up, parameters, clean shutdown."""

from __future__ import annotations

import faulthandler
import importlib
import os
import signal
import sys
import time
import traceback
from typing import Any, Callable, NoReturn, Sequence

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from ..core.errors import ConvoyError, NodeStartError
from ..fleet import status
from .rclpy_internals import RCLError, declared_parameter_names, parameter_overrides


def descriptor(description: str, *, unit: str = '', low: float | None = None,
               high: float | None = None, read_only: bool = False,
               integer: bool = False) -> ParameterDescriptor:
    """A ParameterDescriptor with the unit in the description and a range."""
    text = f'{description} [{unit}]' if unit else description
    result = ParameterDescriptor(description=text, read_only=read_only)
    if low is not None or high is not None:
        if integer:
            result.integer_range = [IntegerRange(from_value=int(low if low is not None else -2**31),
                                                 to_value=int(high if high is not None else 2**31 - 1))]
        else:
            result.floating_point_range = [FloatingPointRange(
                from_value=float(low if low is not None else -1e300),
                to_value=float(high if high is not None else 1e300))]
    return result



def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             on_shutdown: Callable[[Node], None] | None = None, drain_s: float = 0.0,
             events_executor: bool = False) -> int:
    """Init rclpy, spin the node until SIGINT/SIGTERM, keep spinning until
    messages stop for ``drain_s`` seconds (to take those already on their
    way; :func:`_spin`), run
    ``on_shutdown`` (e.g. publish a last zero command) while the context is
    still valid, then tear down and end the process. Its exit code: 0, 2
    when the node refused to start (the one-line reason on stderr), 1 on a
    defect (the traceback on stderr), or the node's own ``exit_code`` when it
    stopped itself on an error."""
    try:
        rclpy.init(args=list(args) if args is not None else None,
                   signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:  # e.g. a --params-file that is missing or not YAML
        print(f'[FATAL] cannot start: the ROS arguments are unusable ({_first_line(exc)}): '
              'check --params-file and -p values', file=sys.stderr)
        return 2
    stop = {'requested': False}
    request_stop = _stop_handler(stop, drain_s)
    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    executor = None
    code = 0
    try:
        try:
            node = factory()
            check_overrides(node)
            watch_stop = getattr(node, 'watch_stop', None)  # nodes that stop taking messages on a stop request
            if watch_stop is not None:
                watch_stop(lambda: stop['requested'])
        except (ConvoyError, ParameterException, RCLError, TypeError, ValueError) as exc:
            _refuse(exc)
        else:
            status.announce(node.get_name(), status.Event.STARTED)
            # rclpy's C++ events executor (``events_executor``, the convoy
            # node) costs about half the CPU of the Python
            # SingleThreadedExecutor per message; the test stand-ins keep
            # the SingleThreadedExecutor.
            executor = EventsExecutor() if events_executor else SingleThreadedExecutor()
            executor.add_node(node)
            _spin(executor, stop, drain_s, node)
            if on_shutdown is not None and rclpy.ok():
                on_shutdown(node)
            code = int(getattr(node, 'exit_code', 0) or 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        if node is not None and on_shutdown is not None and rclpy.ok():
            on_shutdown(node)
        code = int(getattr(node, 'exit_code', 0) or 0)
    except Exception:  # a defect: say where, and exit non-zero
        traceback.print_exc()
        code = 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _tear_down(executor, node, code)
    return code  # not reached: _tear_down ends the process


def _refuse(exc: BaseException) -> NoReturn:
    """One line (what is wrong and how to fix it; no traceback, no motion),
    then end at once with code 2, without destroying the node or the
    context: the node has done nothing, and a Fast DDS tear-down can hang
    (TEAR_DOWN_TIMEOUT_S); a refusal must always end with code 2."""
    print(f'[FATAL] {_first_line(exc)}', file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(2)


def _stop_handler(stop: dict[str, bool], drain_s: float) -> Callable[[int, Any], None]:
    """The SIGINT/SIGTERM handler: ask the spin loop to stop, and make sure
    that however the stop goes (a hang in the executor, in a callback) the
    process is gone ``STOP_DEADLINE_S`` after the request, drain time aside."""
    def request_stop(signum: int, frame: Any) -> None:
        if not stop['requested']:
            _arm_backstop((MAX_DRAIN_S if drain_s > 0 else 0.0) + STOP_DEADLINE_S)
        stop['requested'] = True
    return request_stop


def _arm_backstop(seconds: float) -> None:
    """After ``seconds``, print every thread's stack to the log and exit 1.

    faulthandler's watchdog is a C thread: it fires even when the main
    thread is stuck in native code that holds the interpreter lock, where a
    Python timer would never run. Arming it again replaces the deadline."""
    faulthandler.dump_traceback_later(seconds, exit=True)


def check_overrides(node: Node) -> None:
    """A parameter given for this node (params file, -p) that it does not
    declare is a typo: refuse to start instead of using the default."""
    declared = declared_parameter_names(node)
    unknown = sorted(set(parameter_overrides(node)) - declared)
    if unknown:
        raise NodeStartError(f'{node.get_name()}: unknown parameter(s) {", ".join(unknown)}: check the spelling; '
                             f'known: {", ".join(sorted(declared))}')


def _first_line(exc: BaseException) -> str:
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    return ' '.join(lines) if lines else type(exc).__name__


def _spin(executor: Any, stop: dict[str, bool], drain_s: float, node: Node) -> None:
    """Spin until a stop is requested, then on until ``drain_s`` seconds pass
    without a message (the node's ``last_message_s``, monotonic, if it keeps
    one), at most MAX_DRAIN_S: on a loaded machine messages already sent can
    take longer than ``drain_s`` to come in."""
    never = Future()  # spin in the executor's own loop, back here every 0.1 s to see a stop request
    while not stop['requested'] and rclpy.ok():
        executor.spin_until_future_complete(never, timeout_sec=0.1)
    if drain_s <= 0:
        return
    started = time.monotonic()
    while rclpy.ok():
        now = time.monotonic()
        last = max(started, float(getattr(node, 'last_message_s', started)))
        if now >= started + MAX_DRAIN_S or now >= last + drain_s:
            return
        executor.spin_once(timeout_sec=0.02)


# The longest a node keeps taking messages after a stop request (drain_s > 0).
MAX_DRAIN_S = 3.0
# From SIGINT/SIGTERM to the end of the spin at the most, drain time aside;
# past it the process prints its stacks and exits 1: a hang in a callback or
# in the executor is a defect (the fleet runner waits 10 s before SIGKILL).
STOP_DEADLINE_S = 6.0
# The node has done its last work (e.g. sent its last zero command) when the
# tear-down starts. Destroying a node has been seen to hang inside Fast DDS
# (about once in a hundred stops on a loaded machine) holding the
# interpreter lock, so the process then prints its stacks and ends itself
# with status.TEAR_DOWN_HUNG_SIGNAL after this long.
TEAR_DOWN_TIMEOUT_S = 3.0


def _tear_down(executor: Any, node: Node | None, code: int) -> NoReturn:
    """Let go of the node and the context, then end the process with
    ``code`` at once: the interpreter's own exit would run native
    destructors (the DDS participant's among them) that can hang too."""
    # Both backstops run without the interpreter lock: faulthandler's
    # watchdog thread and the kernel's timer (a Python timer thread would
    # wait for the lock forever).
    faulthandler.dump_traceback_later(TEAR_DOWN_TIMEOUT_S, exit=False)
    signal.signal(status.TEAR_DOWN_HUNG_SIGNAL, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, TEAR_DOWN_TIMEOUT_S + 0.5)
    if executor is not None:
        # The executor lets go of the node before it is destroyed.
        if node is not None:
            executor.remove_node(node)
        executor.shutdown()
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def message_class(msgtype: str) -> Any:
    """The Python class of a ROS message type named 'package/msg/Name'."""
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg':
        raise NodeStartError(f'{msgtype!r} is not a message type (package/msg/Name)')
    package, _, name = parts
    return getattr(importlib.import_module(f'{package}.msg'), name)
