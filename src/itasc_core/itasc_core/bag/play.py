"""``play``: replay a bag (``ros2 bag play`` options) with its recorded timing.

    itasc-play BAG [--rate R] [--loop] [--topics T ...] [--start-offset S] [--clock [HZ]]
                   [-e REGEX] [-x REGEX] [--start-paused] [--delay S]

BAG is a ``.mcap`` file or a bag directory written by ``record``, rosbag2 or
the ``rosbags`` library. Messages are republished as the stored bytes (no
decoding), each at its absolute deadline on the monotonic clock
(:class:`.scheduler.PlaybackClock`), with each topic's QoS taken from the
recorded offers (:func:`.qos.adapt_offer_to_recorded_offers`). ``--clock``
publishes ``/clock`` (the bag time being played) so nodes with
``use_sim_time`` follow the bag. Pause and resume with the service
``/itasc_play/pause`` (std_srvs/SetBool: true pauses, false resumes).

Exit codes: 0 played; 2 the bag cannot be opened or bad options; 3 played what
was readable but part of the bag was damaged or had types that are not
installed (the messages say which).
"""

from __future__ import annotations

import argparse
import re
import sys
import threading
import time
from pathlib import Path

import yaml

from itasc_core.cli import parse_with_ros_args
from itasc_core.nodes.shell import stop_on_signals

from .qos import QosProfile, adapt_offer_to_recorded_offers, profile_from_yaml
from .scheduler import PlaybackClock
from .storage import BagError, BagReader


def _positive(value: str) -> float:
    v = float(value)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {value}")
    return v


def _non_negative(value: str) -> float:
    v = float(value)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {value}")
    return v


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="play", description="Replay a rosbag2-compatible MCAP bag.")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("-r", "--rate", type=_positive, default=1.0, help="playback rate factor (default 1)")
    p.add_argument("-l", "--loop", action="store_true", help="start again at the end, indefinitely")
    p.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="play only these topics")
    p.add_argument("-e", "--regex", default="", help="play only topics matching this")
    p.add_argument("-x", "--exclude-regex", default="", help="do not play topics matching this")
    p.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC")
    p.add_argument("--clock", type=_positive, nargs="?", const=40.0, default=0.0, metavar="HZ",
                   help="publish /clock at HZ (default 40 when given without a value)")
    p.add_argument("--start-offset", type=_non_negative, default=0.0, metavar="S",
                   help="start this many seconds into the bag")
    p.add_argument("--playback-duration", type=float, default=-1.0, metavar="S",
                   help="play only this many bag seconds (negative: all)")
    p.add_argument("-p", "--start-paused", action="store_true", help="start paused (resume with the service)")
    p.add_argument("-d", "--delay", type=_non_negative, default=0.0, metavar="S",
                   help="wait this long before playing (each loop)")
    p.add_argument("--wait-for-subscribers", type=_non_negative, default=0.0, metavar="S",
                   help="before playing, wait up to S seconds until every played topic has a subscriber")
    p.add_argument("--qos-profile-overrides-path", type=Path, default=None,
                   help="YAML {topic: {reliability: ..., durability: ..., history: ..., depth: ...}}")
    p.add_argument("--node-name", default="itasc_play")
    p.add_argument("--progress-interval", type=float, default=0.0, metavar="S",
                   help="seconds between progress lines (0: none)")
    args = parse_with_ros_args(p, argv)
    for rx in (args.regex, args.exclude_regex):
        if rx:
            try:
                re.compile(rx)
            except re.error as e:
                p.error(f"bad regular expression {rx!r}: {e}")
    return args


def select_topics(available: list[str], args: argparse.Namespace) -> list[str]:
    """The bag's topics that the options ask for (all when no selection is given)."""
    wanted = {t if t.startswith("/") else "/" + t for t in args.topics}
    excluded = {t if t.startswith("/") else "/" + t for t in args.exclude_topics}
    inc = re.compile(args.regex) if args.regex else None
    exc = re.compile(args.exclude_regex) if args.exclude_regex else None
    out = []
    for name in available:
        if name in excluded or (exc is not None and exc.search(name)):
            continue
        if wanted or inc is not None:
            if name not in wanted and not (inc is not None and inc.search(name)):
                continue
        out.append(name)
    return out


def load_qos_overrides(path: Path | None) -> dict[str, QosProfile]:
    if path is None:
        return {}
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        if not isinstance(doc, dict):
            raise ValueError("expected a mapping of topic -> profile")
        return {str(k): profile_from_yaml(v) for k, v in doc.items()}
    except (OSError, yaml.YAMLError, ValueError, AttributeError, TypeError) as e:
        raise BagError(f"cannot use QoS overrides {path}: {e}") from e


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        reader = BagReader(args.bag)
        topics = reader.topics()
        overrides = load_qos_overrides(args.qos_profile_overrides_path)
        time_range = reader.time_range()
    except BagError as e:
        print(f"play: {e}", file=sys.stderr)
        return 2
    for problem in reader.problems:
        print(f"play: warning: {problem}", file=sys.stderr)
    if time_range is None:
        print(f"play: {args.bag} holds no messages", file=sys.stderr)
        return 3 if reader.problems else 0
    selected = select_topics(sorted(topics), args)
    if not selected:
        print(f"play: none of the bag's topics ({', '.join(sorted(topics))}) is selected", file=sys.stderr)
        return 2
    return _run(args, reader, {t: topics[t] for t in selected}, overrides, time_range)


def _run(args, reader: BagReader, topics: dict, overrides: dict[str, QosProfile], time_range) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import SetBool

    from .ros_shell import message_class, qos_to_rclpy, wait_for_acks

    rclpy.init(args=["--ros-args", *args.ros_args] if args.ros_args else None,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals(lambda: clock.wake())
    node = Node(args.node_name, start_parameter_services=False)
    log = node.get_logger()
    clock = PlaybackClock(rate=args.rate)
    failed_topics: dict[str, str] = {}
    publishers = {}
    for name, info in topics.items():
        try:
            cls = message_class(info.type)
        except LookupError as e:
            failed_topics[name] = str(e)
            print(f"play: not playing {name}: {e}", file=sys.stderr)
            continue
        qos = overrides.get(name) or adapt_offer_to_recorded_offers(info.offered_qos_profiles)
        publishers[name] = node.create_publisher(cls, name, qos_to_rclpy(qos))
        log.info(f"playing {name} [{info.type}] ({qos.reliability}, {qos.durability}, depth {qos.depth})")

    def on_pause(request, response):
        if request.data:
            changed = clock.pause()
        else:
            changed = clock.resume()
        t = clock.bag_now()
        response.success = True
        state = "paused" if request.data else "playing"
        response.message = f"{state} at bag time {t / 1e9:.9f}" + ("" if changed else f" (was already {state})")
        log.info(response.message)
        return response

    node.create_service(SetBool, "~/pause", on_pause)
    clock_pub = None
    if args.clock > 0:
        # the contract's "sensor" QoS for /clock (docs/design.md)
        clock_pub = node.create_publisher(
            Clock, "/clock", QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
        )

    start_ns = time_range[0] + int(args.start_offset * 1e9)
    end_ns = time_range[1]
    if args.playback_duration >= 0:
        end_ns = min(end_ns, start_ns + int(args.playback_duration * 1e9))
    if args.start_paused:
        clock.pause()
    clock.anchor(start_ns)
    stats = {"published": 0, "bytes": 0, "loops": 0, "error": None, "late_sum": 0, "late_max": 0,
             "t_first": 0.0, "t_last": 0.0}
    names = set(publishers)

    def wait_for_subscribers() -> None:
        deadline = time.monotonic() + args.wait_for_subscribers
        while not stop.is_set() and time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in publishers.values()):
                return
            time.sleep(0.02)
        missing = [n for n, p in publishers.items() if p.get_subscription_count() == 0]
        if missing:
            log.warning(f"starting although these topics have no subscriber: {', '.join(missing)}")

    def play_loop() -> None:
        try:
            if args.wait_for_subscribers > 0:
                wait_for_subscribers()
            while not stop.is_set():
                if args.delay > 0 and stop.wait(args.delay):
                    break
                clock.anchor(start_ns)
                started.set()
                for msg in reader.messages(topics=names, start_ns=start_ns):
                    if msg.log_time_ns > end_ns:
                        break
                    if not clock.wait_until(msg.log_time_ns, stop):
                        return
                    publishers[msg.topic].publish(msg.data)
                    # lateness of the publish against its deadline: the schedule's accuracy
                    due = clock.deadline(msg.log_time_ns)
                    if due is not None:
                        late = time.monotonic_ns() - due
                        stats["late_sum"] += late
                        stats["late_max"] = max(stats["late_max"], late)
                    if stats["published"] == 0:
                        stats["t_first"] = time.monotonic()
                    stats["published"] += 1
                    stats["bytes"] += len(msg.data)
                if stop.is_set():
                    return
                stats["loops"] += 1
                if not args.loop:
                    # the bag time reaches its end before playback counts as done (for /clock followers)
                    clock.wait_until(end_ns, stop)
                    return
        except Exception as e:  # noqa: BLE001 - report instead of a traceback from a thread
            stats["error"] = repr(e)
        finally:
            stats["t_last"] = time.monotonic()
            stop.set()
            clock.wake()

    started = threading.Event()

    def clock_loop() -> None:
        # /clock starts with the playback: no ticks while waiting for subscribers or the delay
        while not started.wait(0.05):
            if stop.is_set():
                return
        period = 1e9 / args.clock
        t0 = time.monotonic_ns()
        k = 0
        while not stop.is_set():
            msg = Clock()
            t = clock.bag_now()
            msg.clock.sec, msg.clock.nanosec = divmod(t, 1_000_000_000)
            clock_pub.publish(msg)
            k += 1
            # absolute tick times: no drift from publish cost
            delay = (t0 + k * period - time.monotonic_ns()) / 1e9
            if delay > 0:
                stop.wait(delay)

    executor = SingleThreadedExecutor()
    executor.add_node(node)
    player = threading.Thread(target=play_loop, name="player", daemon=True)
    player.start()
    ticker = None
    if clock_pub is not None:
        ticker = threading.Thread(target=clock_loop, name="clock", daemon=True)
        ticker.start()
    next_progress = time.monotonic() + args.progress_interval
    while not stop.is_set():
        executor.spin_once(timeout_sec=0.05)
        if args.progress_interval > 0 and time.monotonic() >= next_progress:
            next_progress += args.progress_interval
            print(f"played {stats['published']} messages, {stats['bytes'] / 1e6:.1f} MB, "
                  f"bag time {(clock.bag_now() - time_range[0]) / 1e9:.2f} s", flush=True)
    player.join(timeout=2.0)
    if ticker is not None:
        ticker.join(timeout=2.0)
    # let reliable subscribers receive the tail before the publishers go away
    wait_for_acks(publishers.values(), 2.0)
    n = stats["published"]
    wall = max(1e-9, stats["t_last"] - stats["t_first"])
    summary = f"played {n} messages ({stats['bytes'] / 1e6:.1f} MB) from {args.bag}"
    if n > 1:
        summary += (f" in {wall:.2f} s ({n / wall:.0f} msg/s, {stats['bytes'] / 1e6 / wall:.1f} MB/s); "
                    f"publish after deadline: mean {stats['late_sum'] / n / 1e6:.3f} ms, "
                    f"max {stats['late_max'] / 1e6:.3f} ms")
    print(summary, flush=True)
    code = 0
    if stats["error"]:
        print(f"play: playback stopped: {stats['error']}", file=sys.stderr)
        code = 1
    if reader.problems or failed_topics:
        for problem in reader.problems:
            print(f"play: warning: {problem}", file=sys.stderr)
        code = code or 3
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
