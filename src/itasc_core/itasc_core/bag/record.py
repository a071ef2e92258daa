"""``record``: write topics to a rosbag2-compatible MCAP bag (``ros2 bag record`` options).

    itasc-record -o OUT (--all | TOPIC ... | -e REGEX) [-x REGEX] [--compression-format zstd|lz4|none]
                 [-b BYTES] [-d SECONDS] [--use-sim-time]

Every topic is received on a *raw* subscription: the bytes the middleware
delivered are stored as they are, so any type works without decoding and
nothing is re-serialised (rclpy's ``serialize_message`` can return different
bytes, which other readers reject). Topics that appear later are picked up by
polling the graph every ``--polling-interval`` ms. The subscription QoS is
adapted to what the publishers offer (rosbag2's rule, see
:func:`.qos.adapt_request_to_offers`) and the offers are stored per channel.

The receiving thread drains all subscription queues per wake-up
(:class:`_RawTaker`) and only queues (topic, bytes, receive time, send
time); a writer thread does the MCAP work, so a slow chunk compression does
not stall reception. SIGINT and SIGTERM finish the bag (summary, ``metadata.yaml``).
After SIGKILL everything up to the last closed chunk is readable (a chunk is
closed when full or ``--max-chunk-age`` seconds after its first message).
"""

from __future__ import annotations

import argparse
import collections
import datetime
import re
import sys
import threading
import time
from dataclasses import dataclass, field

from itasc_core.cli import parse_with_ros_args
from itasc_core.nodes.shell import stop_on_signals

from .qos import QosProfile, adapt_request_to_offers
from .storage import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagError, BagWriteError, BagWriter

PRESETS = {
    # rosbag2's MCAP storage preset profiles (rosbag2_storage_mcap)
    "none": {},
    "fastwrite": {"compression": "none"},
    "zstd_fast": {"compression": "zstd"},
    "zstd_small": {"compression": "zstd", "chunk_size": 4 * 1024 * 1024},
}


@dataclass
class TopicFilter:
    """Which discovered topics to record (rosbag2's rules for --all/--topics/--regex/--exclude)."""

    all_topics: bool = False
    topics: list[str] = field(default_factory=list)
    regex: str = ""
    exclude_regex: str = ""
    exclude_topics: list[str] = field(default_factory=list)
    include_hidden: bool = False

    def __post_init__(self) -> None:
        self._include = re.compile(self.regex) if self.regex else None
        self._exclude = re.compile(self.exclude_regex) if self.exclude_regex else None
        self._names = {_absolute(t) for t in self.topics}
        self._excluded = {_absolute(t) for t in self.exclude_topics}

    def wants(self, name: str) -> bool:
        if name in self._excluded:
            return False
        if self._exclude is not None and self._exclude.search(name):
            return False
        if name in self._names:
            return True
        if not self.include_hidden and any(part.startswith("_") for part in name.split("/")):
            return False
        if self.all_topics:
            return True
        return self._include is not None and self._include.search(name) is not None


def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="record", description="Record ROS 2 topics into a rosbag2-compatible MCAP bag."
    )
    p.add_argument("topics_positional", nargs="*", metavar="TOPIC", help="topics to record")
    p.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="topics to record")
    p.add_argument("-o", "--output", help="bag directory (or a single file if it ends in .mcap); "
                   "default: rosbag2_YYYY_MM_DD-HH_MM_SS")
    p.add_argument("-a", "--all", action="store_true", help="record all topics (not hidden ones)")
    p.add_argument("--all-topics", action="store_true", help="same as --all")
    p.add_argument("-e", "--regex", default="", help="record topics matching this regular expression")
    p.add_argument("-x", "--exclude-regex", default="", help="do not record topics matching this")
    p.add_argument("--exclude-topics", nargs="+", default=[], metavar="TOPIC")
    p.add_argument("--include-hidden-topics", action="store_true")
    p.add_argument("--include-unpublished-topics", action="store_true",
                   help="also subscribe to topics that have no publisher yet (default QoS)")
    p.add_argument("--no-discovery", action="store_true", help="only record topics present at start")
    p.add_argument("-p", "--polling-interval", type=int, default=100, metavar="MS",
                   help="graph polling period for new topics (default 100 ms)")
    p.add_argument("--compression-format", "--chunk-compression", dest="compression", default=None,
                   choices=sorted(COMPRESSIONS), help="MCAP chunk compression (default zstd)")
    p.add_argument("--storage-preset-profile", choices=sorted(PRESETS), default=None,
                   help="rosbag2 MCAP presets: fastwrite (no compression), zstd_fast, zstd_small")
    p.add_argument("--chunk-size", type=int, default=None, metavar="BYTES",
                   help=f"MCAP chunk size (default {DEFAULT_CHUNK_SIZE})")
    p.add_argument("--max-chunk-age", type=float, default=1.0, metavar="S",
                   help="close a chunk at the latest this long after its first message (default 1 s): "
                   "the most a SIGKILL can lose")
    p.add_argument("-b", "--max-bag-size", type=int, default=0, metavar="BYTES",
                   help="split into a new file at this size (0: off)")
    p.add_argument("-d", "--max-bag-duration", type=float, default=0, metavar="S",
                   help="split into a new file after this many seconds (0: off)")
    p.add_argument("--use-sim-time", action="store_true",
                   help="stamp messages with /clock time; nothing is written before the first /clock")
    p.add_argument("--node-name", default="itasc_record")
    p.add_argument("--qos-depth", type=int, default=1000,
                   help="subscription queue depth: absorbs bursts while the writer is busy")
    p.add_argument("--custom-data", nargs="*", default=[], metavar="KEY=VALUE")
    p.add_argument("--progress-interval", type=float, default=1.0, metavar="S",
                   help="seconds between progress lines (0: none)")
    args = parse_with_ros_args(p, argv)
    args.topics = list(args.topics) + list(args.topics_positional)
    if not (args.all or args.all_topics or args.topics or args.regex):
        p.error("say what to record: --all, a list of topics, or --regex")
    for rx in (args.regex, args.exclude_regex):
        if rx:
            try:
                re.compile(rx)
            except re.error as e:
                p.error(f"bad regular expression {rx!r}: {e}")
    if args.polling_interval <= 0:
        p.error("--polling-interval must be positive")
    custom = {}
    for item in args.custom_data:
        if "=" not in item:
            p.error(f"--custom-data takes KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        custom[k] = v
    args.custom = custom or None
    preset = PRESETS.get(args.storage_preset_profile or "none", {})
    args.compression = args.compression or preset.get("compression", "zstd")
    args.chunk_size = args.chunk_size or preset.get("chunk_size", DEFAULT_CHUNK_SIZE)
    if not args.output:
        args.output = datetime.datetime.now().strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    return args


class _WriterThread(threading.Thread):
    """Owns the BagWriter: takes topic declarations and messages from one queue, in order."""

    def __init__(self, writer: BagWriter, progress_interval: float):
        super().__init__(name="bag-writer", daemon=True)
        self.writer = writer
        self.queue: collections.deque = collections.deque()
        self.wake = threading.Event()
        self.stop_requested = False
        self.error: str | None = None
        self.progress_interval = progress_interval
        self._tty = sys.stdout.isatty()

    def put(self, item: tuple) -> None:
        self.queue.append(item)
        self.wake.set()

    def run(self) -> None:
        next_progress = time.monotonic() + self.progress_interval
        while True:
            self.wake.wait(0.05)
            self.wake.clear()
            try:
                while self.queue:
                    item = self.queue.popleft()
                    if item[0] == "t":
                        _, name, type_name, offers, type_hash = item
                        self.writer.add_topic(name, type_name, offers, type_hash)
                    else:
                        _, name, data, recv, send = item
                        self.writer.write(name, data, recv, send)
                self.writer.maybe_flush()
            except BagWriteError as e:
                self.error = str(e)
                self.queue.clear()
                return
            except Exception as e:  # noqa: BLE001 - a writer bug must still end in a closed bag and a message
                self.error = f"internal error while writing: {e!r}"
                self.queue.clear()
                return
            now = time.monotonic()
            if self.progress_interval > 0 and now >= next_progress:
                next_progress = now + self.progress_interval
                self.print_progress()
            if self.stop_requested and not self.queue:
                return

    def print_progress(self, final: bool = False) -> None:
        s = self.writer.stats
        line = f"recorded {s.message_count} messages, {s.bytes_written / 1e6:.1f} MB, {s.topics} topics"
        if s.files > 1:
            line += f", {s.files} files"
        if self._tty and not final:
            print("\r" + line, end="", flush=True)  # one updating line on a terminal
        elif self._tty:
            print("\n" + line, flush=True)
        else:
            print(line, flush=True)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        writer = BagWriter(
            args.output,
            compression=args.compression,
            chunk_size=args.chunk_size,
            max_bag_size=args.max_bag_size,
            max_bag_duration_ns=int(args.max_bag_duration * 1e9),
            max_chunk_age_s=args.max_chunk_age,
            custom_data=args.custom,
        )
    except BagError as e:
        print(f"record: {e}", file=sys.stderr)
        return 2
    return _run(args, writer)


class _RawTaker:
    """Takes every queued message of the raw subscriptions with one wait per batch.

    rclpy's executors wrap each message in a task and rebuild the wait set per
    callback; at the experiment's ~4000 messages/s that cost more than one core
    here. This waits on all subscriptions at once and drains each ready queue,
    which keeps up with the full topic set (benchmarks/bags.py). It uses the
    same ``_rclpy.WaitSet``/``take_message`` calls as ``rclpy.executors``.
    """

    MAX_BATCH = 2000  # per subscription and wake-up, so one busy topic cannot starve the others

    def __init__(self, context) -> None:
        self._context = context
        self._subs: list[tuple[object, object]] = []  # (subscription, handler(data, info))
        self._wait_set = None

    def add(self, subscription, handler) -> None:
        self._subs.append((subscription, handler))
        self._wait_set = None

    def spin_once(self, timeout_s: float) -> int:
        from contextlib import ExitStack

        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        if not self._subs:
            time.sleep(timeout_s)
            return 0
        with ExitStack() as stack:
            for sub, _ in self._subs:
                stack.enter_context(sub.handle)
            stack.enter_context(self._context.handle)
            if self._wait_set is None:
                self._wait_set = _rclpy.WaitSet(len(self._subs), 0, 0, 0, 0, 0, self._context.handle)
            ws = self._wait_set
            ws.clear_entities()
            for sub, _ in self._subs:
                ws.add_subscription(sub.handle)
            ws.wait(int(timeout_s * 1e9))
            ready = set(ws.get_ready_entities("subscription"))
            n = 0
            for sub, handler in self._subs:
                if sub.handle.pointer not in ready:
                    continue
                for _ in range(self.MAX_BATCH):
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if taken is None:
                        break
                    handler(taken[0], taken[1])
                    n += 1
            return n


def _run(args: argparse.Namespace, writer: BagWriter) -> int:
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from .ros_shell import message_class, qos_from_rclpy, qos_to_rclpy
    from .schema import type_hash as file_type_hash

    rclpy.init(args=["--ros-args", *args.ros_args] if args.ros_args else None,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = stop_on_signals()

    node = Node(args.node_name, enable_rosout=False, start_parameter_services=False)
    log = node.get_logger()
    filt = TopicFilter(
        all_topics=args.all or args.all_topics,
        topics=args.topics,
        regex=args.regex,
        exclude_regex=args.exclude_regex,
        exclude_topics=args.exclude_topics,
        include_hidden=args.include_hidden_topics,
    )
    wt = _WriterThread(writer, args.progress_interval)
    wt.start()
    taker = _RawTaker(node.context)
    subscriptions: dict[str, object] = {}
    skipped: dict[str, str] = {}
    sim_now = [0]  # latest /clock (ns) with --use-sim-time

    if args.use_sim_time:
        from rosgraph_msgs.msg import Clock

        def on_clock(msg, _info) -> None:
            sim_now[0] = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

        clock_sub = node.create_subscription(
            Clock, "/clock", lambda _m: None, QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        taker.add(clock_sub, on_clock)

    def make_handler(topic: str):
        put = wt.put
        if args.use_sim_time:
            def handler(data, info):
                if sim_now[0] > 0:  # no /clock yet: rosbag2 writes nothing either
                    put(("m", topic, data, sim_now[0], info["source_timestamp"]))
        else:
            def handler(data, info):
                put(("m", topic, data, info["received_timestamp"], info["source_timestamp"]))
        return handler

    def discover() -> None:
        for name, types in node.get_topic_names_and_types():
            if name in subscriptions or name in skipped or not filt.wants(name):
                continue
            if len(types) != 1:
                skipped[name] = f"it has several types ({', '.join(types)})"
                log.warning(f"not recording {name}: {skipped[name]}")
                continue
            type_name = types[0]
            infos = node.get_publishers_info_by_topic(name)
            if not infos and not args.include_unpublished_topics:
                continue  # a subscriber-only topic; record it once someone publishes
            try:
                cls = message_class(type_name)
            except LookupError as e:
                skipped[name] = str(e)
                log.error(f"not recording {name}: {e}")
                continue
            offers = [qos_from_rclpy(i.qos_profile) for i in infos]
            type_hash = ""
            for i in infos:
                h = str(getattr(i, "topic_type_hash", "") or "")
                if h.startswith("RIHS"):
                    type_hash = h
                    break
            type_hash = type_hash or file_type_hash(type_name)
            request = (adapt_request_to_offers(offers, depth=args.qos_depth) if offers
                       else QosProfile(depth=args.qos_depth))
            wt.put(("t", name, type_name, offers, type_hash))
            sub = node.create_subscription(cls, name, lambda _m: None, qos_to_rclpy(request), raw=True)
            subscriptions[name] = sub
            taker.add(sub, make_handler(name))
            log.info(
                f"recording {name} [{type_name}] ({request.reliability}, {request.durability}, "
                f"{len(offers)} publisher(s))"
            )

    discover()
    print(f"recording to {writer.output} (chunk compression {writer.compression})", flush=True)
    poll_s = args.polling_interval / 1000.0
    next_poll = time.monotonic() + poll_s
    try:
        while not stop.is_set() and wt.is_alive():
            taker.spin_once(timeout_s=min(0.05, poll_s))
            if not args.no_discovery and time.monotonic() >= next_poll:
                next_poll = time.monotonic() + poll_s
                discover()
    except Exception as e:  # noqa: BLE001 - the bag must still be closed
        log.error(f"stopping on an error while receiving: {e!r}")
    for sub in list(subscriptions.values()):
        node.destroy_subscription(sub)
    wt.stop_requested = True
    wt.wake.set()
    wt.join()
    code = 0
    try:
        writer.close()
    except BagWriteError as e:
        wt.error = wt.error or str(e)
    if wt.error:
        hint = ("report this as a bug" if wt.error.startswith("internal error")
                else "free disk space (or raise the file size limit) and record again")
        print(f"record: recording stopped: {wt.error}. The data written before it is in {writer.output} "
              f"(itasc-bag-info --reindex {writer.output} makes it a complete bag); {hint}.", file=sys.stderr)
        code = 1
    wt.print_progress(final=True)
    print(f"bag written: {writer.output}", flush=True)
    if skipped:
        for name, why in skipped.items():
            print(f"record: {name} was not recorded: {why}", file=sys.stderr)
        code = code or 3
    node.destroy_node()
    rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
