"""What every node shell of the project does the same way.

- :func:`qos`: the interface contract's QoS profiles, and :data:`OVERRIDABLE`
  for the streams whose QoS users may change with ROS 2's standard
  ``qos_overrides.<topic>.<publisher|subscription>.*`` parameters;
- :func:`split_ros_args`: a program's own options apart from its ROS arguments;
- :class:`Throttle`: rate-limited log lines that count every occurrence, for
  ``/diagnostics``;
- :func:`stamp_fault`: whether a message's stamp is ahead of the clock, a
  duplicate or older than the last one taken; :func:`clock_restarted`:
  whether it and the node's clock went back (a sim or bag started again);
- :func:`descriptor`: a parameter read at start-up only (refused while running) or changeable;
- :func:`parameter_help`: the ``--help`` table of a node's parameters;
- :func:`stop_on_signals`: SIGINT and SIGTERM as a stop request, with ROS still up;
- :func:`run`: the body of a node's ``main()``, and :func:`exit_status` of a ``SystemExit``.

rclpy is imported inside the functions, so importing this module stays cheap
(``--help`` answers without loading ROS).
"""

from __future__ import annotations

import argparse
import gc
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rclpy.node import Node
    from rclpy.qos import QoSProfile
    from rclpy.qos_overriding_options import QoSOverridingOptions

#: reliability, durability, history and depth of a stream may be overridden (made on first use)
OVERRIDABLE: QoSOverridingOptions

#: ``kind -> (best effort, transient local, default depth)`` of :func:`qos`
_QOS_KINDS: dict[str, tuple[bool, bool, int]] = {
    "sensor": (True, False, 5),
    "reliable": (False, False, 10),
    "latched": (False, True, 1),
    # best effort as sensors offer it, deep enough that a stalled process delays readings instead of dropping them
    "sensor_queue": (True, False, 100),
}


def qos(kind: str, depth: int | None = None) -> QoSProfile:
    """The contract's QoS profile of ``kind`` (keep last ``depth`` messages; ``None``: the kind's own depth).

    ``sensor``: best effort, depth 5. ``reliable``: reliable, depth 10.
    ``latched``: reliable and transient local, depth 1 (a late subscriber
    still gets the last message). ``sensor_queue``: best effort, depth 100,
    for a node that drains every reading at its step. Raises ``ValueError``
    for any other kind.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    try:
        best_effort, transient_local, default_depth = _QOS_KINDS[kind]
    except KeyError:
        raise ValueError(f"unknown QoS kind {kind!r}: one of {', '.join(_QOS_KINDS)}") from None
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=default_depth if depth is None else int(depth),
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE,
    )


def __getattr__(name: str) -> Any:
    """``OVERRIDABLE``, made on first use so that importing this module does not import rclpy."""
    if name == "OVERRIDABLE":
        from rclpy.qos import QoSPolicyKind
        from rclpy.qos_overriding_options import QoSOverridingOptions

        value = QoSOverridingOptions([QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY,
                                      QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH])
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """``(own, ros)``: the program's own arguments, and the ROS arguments (without their markers).

    As rcl reads a command line: the ROS arguments run from each
    ``--ros-args`` to the next ``--`` or the end, and there may be several
    such sections; everything else is the program's own. ``ros`` is the
    sections joined, for ``rclpy.init(args=["--ros-args", *ros])``. Only
    ``own`` is the program's to parse, so an unknown option there is a mistake
    to report rather than a ROS argument.
    """
    own: list[str] = []
    ros: list[str] = []
    in_ros = False
    for a in argv:
        if a == "--ros-args":
            in_ros = True
        elif in_ros and a == "--":
            in_ros = False
        elif in_ros:
            ros.append(a)
        else:
            own.append(a)
    return own, ros


class Throttle:
    """Keyed log lines, each key at most once per ``period``; every call is counted.

    The period runs on the wall clock (``clock``, default
    :func:`time.monotonic`), so a paused or replayed sim clock neither
    silences a flood nor lets it through. ``counts[key]`` is how many times
    ``key`` occurred, logged or not, for a node's ``/diagnostics``.
    Thread-safe: a node may report from its executor and a worker thread.
    """

    def __init__(self, logger: Any, period: float = 1.0, clock: Callable[[], float] = time.monotonic):
        """``logger``: has ``warning`` and ``error`` (an rclpy logger); ``period`` in seconds."""
        self.logger = logger
        self.period = float(period)
        self.clock = clock
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}
        self._lock = threading.Lock()

    def _log(self, level: str, key: str, text: str, period: float | None) -> bool:
        now = self.clock()
        with self._lock:
            self.counts[key] = self.counts.get(key, 0) + 1
            last = self._last.get(key)
            if last is not None and now - last < (self.period if period is None else period):
                return False
            self._last[key] = now
        # one call site per level: rclpy's logger fixes a call site's severity on its first call, and raises
        # ValueError when the same line logs at another
        if level == "error":
            self.logger.error(text)
        else:
            self.logger.warning(text)
        return True

    def warn(self, key: str, text: str, period: float | None = None) -> bool:
        """Count ``key`` and log ``text`` as a warning unless ``key`` was logged within ``period`` s
        (``None``: the throttle's period). True when it was logged."""
        return self._log("warning", key, text, period)

    def error(self, key: str, text: str, period: float | None = None) -> bool:
        """As :meth:`warn`, at the error level."""
        return self._log("error", key, text, period)

    def diagnostics(self, prefix: str = "warnings.") -> dict[str, str]:
        """The counts as diagnostic key-values: ``{prefix + key: count}``, keys sorted."""
        with self._lock:
            counts = dict(self.counts)
        return {f"{prefix}{k}": str(n) for k, n in sorted(counts.items())}


#: a stamp this much [s] older than the last one taken is a restarted clock (a sim or a bag started again):
#: taken, so the node follows it
CLOCK_RESTART = 1.0


def to_stamp(t: float) -> Any:
    """``t`` [s] as a ``builtin_interfaces/Time``."""
    from builtin_interfaces.msg import Time

    sec = math.floor(t)
    return Time(sec=int(sec), nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def stamp_fault(stamp: float, last: float | None, now: float, max_ahead: float,
                restarts: bool = True) -> tuple[str, str] | None:
    """What is wrong with a message stamped ``stamp`` [s]: ``None``, or ``(kind, text)``.

    ``kind`` is ``"stamp_ahead"`` (more than ``max_ahead`` s ahead of the
    node's clock ``now`` [s]; not checked while ``now`` is 0, a sim clock
    before its first ``/clock``), ``"stamp_duplicate"`` (equal to ``last``,
    the stamp of the last message taken) or ``"stamp_old"`` (older than
    ``last`` by at most :data:`CLOCK_RESTART` s; further back is a restarted
    clock and taken, unless ``restarts`` is False: a node whose state is not
    for a restarted clock refuses it too). A non-finite stamp is ``"stamp_ahead"``.
    """
    if not math.isfinite(stamp):
        return "stamp_ahead", f"stamp {stamp}"
    if now > 0.0 and stamp > now + max_ahead:
        return "stamp_ahead", f"stamp {stamp:.3f} s is {stamp - now:.3f} s ahead of the clock"
    if last is not None and stamp == last:
        return "stamp_duplicate", f"stamp {stamp:.3f} s again (a duplicate)"
    if last is not None and stamp < last and (not restarts or last - CLOCK_RESTART <= stamp):
        return "stamp_old", f"stamp {stamp:.3f} s before the last one taken ({last:.3f} s)"
    return None


def clock_restarted(stamp: float, last: float | None, now: float) -> bool:
    """Whether a message stamped ``stamp`` [s] comes from a clock that started again (a sim, cell or bag
    restarted): it and the node's clock ``now`` [s] are both more than :data:`CLOCK_RESTART` s before
    ``last``, the stamp of the last message taken (``stamp < last - CLOCK_RESTART`` and
    ``now < last - CLOCK_RESTART``). A single stale message leaves the node's clock where it was and is no
    restart; nor is anything before the first message taken (``last`` None) or a non-finite stamp.
    """
    return last is not None and stamp < last - CLOCK_RESTART and now < last - CLOCK_RESTART


def descriptor(runtime: bool = False, dynamic_typing: bool = False,
               bounds: tuple[float, float] | tuple[int, int] | None = None) -> Any:
    """A new ``ParameterDescriptor`` for one parameter: read-only ("read at start-up") unless the node acts
    on changes of it while it runs (``runtime``), so that ``ros2 param set`` of a start-up parameter is
    refused instead of taken and ignored; ``dynamic_typing`` for a value whose type a default cannot fix
    (an empty list, a number or a string); ``bounds`` ``(lowest, highest)``, both included, for a number
    (ints: an integer parameter's), which rclpy then enforces on every value, the files' included."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    d = ParameterDescriptor(read_only=not runtime, dynamic_typing=dynamic_typing,
                            description="" if runtime else "read at start-up")
    if bounds is not None:
        lo, hi = bounds
        if isinstance(lo, int) and isinstance(hi, int):
            d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    return d


#: bounds of a number that must be positive (rclpy's ranges include their ends)
POSITIVE = (1e-9, math.inf)
#: of a number that must not be negative
NON_NEGATIVE = (0.0, math.inf)
#: of a share or a probability
UNIT_INTERVAL = (0.0, 1.0)
#: of an integer count of at least one
COUNT = (1, 2**62)


def parameter_help(table: dict[str, tuple[Any, str, str]], title: str) -> str:
    """The ``--help`` lines of a parameter table ``name -> (default, unit, meaning)`` under ``title``:
    one line per parameter, ``name  default  [unit]  meaning``."""
    width = max(len(n) for n in table) + 1
    lines = [title]
    for name, (default, unit, text) in table.items():
        shown = repr(default) if isinstance(default, str) else str(default)  # '' stays visible
        lines.append(f"  {name:{width}s} {shown:14s} [{unit}] {text}")
    return "\n".join(lines)


def exit_status(e: SystemExit) -> int:
    """The exit status a ``SystemExit`` asks for; a message goes to stderr and gives 2 (a usage error)."""
    if e.code is None:
        return 0
    if isinstance(e.code, int):
        return e.code
    print(e.code, file=sys.stderr)
    return 2


def stop_on_signals(wake: Callable[[], None] | None = None) -> threading.Event:
    """Make SIGINT and SIGTERM set the returned event (and call ``wake``) instead of stopping ROS.

    For a program started with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``:
    ROS stays up after Ctrl-C, so the program's last messages (a robot left at
    rest, a bag's end) still go out before it shuts ROS down itself.
    """
    stop = threading.Event()

    def on_signal(_signum, _frame) -> None:  # noqa: ANN001 - signal handler signature
        stop.set()
        if wake is not None:
            wake()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


#: wall seconds the spinning waits at most before it looks at a stop request (a signal handler runs only
#: once the wait returns)
_STOP_POLL_S = 0.05


def settle_heap() -> None:
    """Collect once, then exempt everything alive from the garbage collector (``gc.freeze``): what start-up
    built (the model, the message classes, the task) is kept for the node's life, so the collector's passes
    walk only what the node makes while it runs. Called again after a rebuild (a task reset), it first
    returns the frozen objects to the collector, so the old ones are freed."""
    gc.unfreeze()
    gc.collect()
    gc.freeze()


def run(make_node: Callable[[], Node], argv: list[str] | None = None,
        parser: argparse.ArgumentParser | None = None) -> int:
    """The body of a node's ``main()``: parse, start ROS, spin, stop cleanly; returns the exit status.

    ``argv``: the command line without the program name (default
    ``sys.argv[1:]``). ``parser`` parses the program's own options (those
    outside ``--ros-args ... --``) before ROS starts, so ``--help`` and a
    mistyped option answer at once. Then ``make_node()`` is spun by rclpy's
    events executor (its C++ executor: a fraction of the default one's cost
    per callback) until Ctrl-C, SIGTERM or an external shutdown; a ``SystemExit`` with a message from it (a
    configuration the node cannot start with) prints the message, without a
    traceback, and gives 2.

    The parameter files and ``-p`` overrides are checked before anything
    starts (:mod:`itasc_core.parameter_files`): a file that is not YAML, a
    value of the wrong type or outside its declared range, or a parameter
    the node does not declare is named with its file and key, and gives 2.

    Optional parts of the node: ``start()`` is called once its parameters
    are checked, before spinning (then the heap is settled,
    :func:`settle_heap`); ``done`` (a ``threading.Event``) ends the
    spinning when set, for a node that ends its own run; ``shutdown()`` is
    called after spinning (of a started node), before ``destroy_node()``,
    and an int it returns is the exit status. After Ctrl-C or SIGTERM ROS is still up in
    ``shutdown()`` (:func:`stop_on_signals`), so it may publish and spin
    ``node.executor``; ``node.context.ok()`` is false only after an external
    shutdown of the context.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros = split_ros_args(argv)
    if parser is not None:
        try:
            parser.parse_args(own)
        except SystemExit as e:  # --help, or argparse has said what is wrong
            return exit_status(e)

    from itasc_core import parameter_files as pf

    prog = Path(sys.argv[0]).name
    try:
        sources = pf.read_sources(ros)
    except pf.ParameterFileError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return 2

    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=["--ros-args", *ros] if ros else [], signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as e:
        print(f"{prog}: ROS could not start with these arguments: {e}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    node = None
    executor = None
    status = 0
    started = False
    try:
        try:
            node = make_node()
        except ParameterException as e:
            # its constructor failed: the node's name is not known, so every node's sections say where
            print(f"{prog}: {pf.describe(e, pf.origins(sources))}", file=sys.stderr)
            status = 2
            return status
        set_at = pf.origins(sources, node.get_name(), node.get_fully_qualified_name())
        wrong = pf.unknown(set_at, node.has_parameter, list(node.get_parameters_by_prefix("")))
        if wrong:
            print("\n".join(f"{prog}: {w}" for w in wrong), file=sys.stderr)
            status = 2
            return status
        started = True
        start = getattr(node, "start", None)
        if callable(start):
            start()
        settle_heap()
        executor = EventsExecutor()
        executor.add_node(node)
        done = getattr(node, "done", None)
        while rclpy.ok() and not stop.is_set() and not (done is not None and done.is_set()):
            executor.spin_once(timeout_sec=_STOP_POLL_S)
    except SystemExit as e:
        status = exit_status(e)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # the context shut down under a wait (an external shutdown): an error only while it is still up
        if rclpy.ok():
            raise
    finally:
        if started:
            shutdown = getattr(node, "shutdown", None)
            if callable(shutdown):
                try:
                    result = shutdown()
                except (KeyboardInterrupt, ExternalShutdownException):
                    result = None  # the context shut down while finishing: the node is destroyed all the same
                if type(result) is int and not status:
                    status = result
        if executor is not None:
            executor.shutdown(timeout_sec=0.0)
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return status
