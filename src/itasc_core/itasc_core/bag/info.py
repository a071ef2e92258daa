"""``bag_info``: what a bag holds, like ``ros2 bag info``.

    itasc-bag-info BAG [--fast] [--reindex]

Prints files, size, storage, duration, start and end, message count, chunk
compression, and per topic: type, count, mean frequency, stored bytes and
serialization format. Without ``--fast`` every chunk is read (that gives
per-topic sizes and checks the whole file); with it only the MCAP summary is
used. ``--reindex`` first repairs a bag directory whose recorder was killed
(see :func:`.storage.reindex`). Exit codes: 0 fine; 2 not a bag; 3 damaged (what was readable is shown).
"""

from __future__ import annotations

import argparse
import datetime
import sys
from dataclasses import dataclass, field
from pathlib import Path

from .storage import BagError, BagReader, reindex


@dataclass
class TopicStats:
    name: str
    type: str
    serialization_format: str
    count: int = 0
    bytes: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    @property
    def frequency_hz(self) -> float | None:
        """Mean rate over the topic's own span: (count - 1) / (last - first)."""
        if self.count < 2 or self.first_ns is None or self.last_ns is None or self.last_ns <= self.first_ns:
            return None
        return (self.count - 1) / ((self.last_ns - self.first_ns) / 1e9)


@dataclass
class BagInfo:
    path: Path
    files: list[Path]
    size: int
    storage: str
    ros_distro: str
    start_ns: int | None
    end_ns: int | None
    message_count: int
    compression: list[str]
    metadata_compression: str
    topics: list[TopicStats] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    sizes_known: bool = True


def collect(path: Path | str, fast: bool = False) -> BagInfo:
    """Gather the figures; BagError if ``path`` is not a bag at all."""
    reader = BagReader(path)
    topics = reader.topics()
    stats = {n: TopicStats(n, t.type, t.serialization_format) for n, t in topics.items()}
    if fast:
        for n, t in topics.items():
            stats[n].count = t.message_count
        sizes_known = False
    else:
        for m in reader.messages():
            s = stats.get(m.topic)
            if s is None:
                continue
            s.count += 1
            s.bytes += len(m.data)
            s.first_ns = m.log_time_ns if s.first_ns is None else min(s.first_ns, m.log_time_ns)
            s.last_ns = m.log_time_ns if s.last_ns is None else max(s.last_ns, m.log_time_ns)
        sizes_known = True
        # a later scan may have added channels only seen in chunks
        for n, t in reader.topics().items():
            stats.setdefault(n, TopicStats(n, t.type, t.serialization_format))
    tr = reader.time_range()
    if fast and tr is not None:
        # per-topic spans are not in the summary; use the bag's span for the mean rate
        for s in stats.values():
            s.first_ns, s.last_ns = tr
    compression: set[str] = set()
    size = 0
    for p in reader.files:
        fs = reader.summary(p)
        compression |= fs.compression
        size += fs.size
    if reader.path.is_dir():
        meta_file = reader.path / "metadata.yaml"
        if meta_file.exists():
            size += meta_file.stat().st_size
    meta = reader.metadata
    if meta is None and reader.files:
        meta = reader.summary(reader.files[0]).metadata
    return BagInfo(
        path=reader.path,
        files=list(reader.files),
        size=size,
        storage="mcap",
        ros_distro=(meta.ros_distro if meta else "") or "unknown",
        start_ns=tr[0] if tr else None,
        end_ns=tr[1] if tr else None,
        message_count=sum(s.count for s in stats.values()),
        compression=sorted(compression),
        metadata_compression=(f"{meta.compression_format} ({meta.compression_mode})"
                              if meta and meta.compression_format else ""),
        topics=sorted(stats.values(), key=lambda s: s.name),
        problems=list(reader.problems),
        sizes_known=sizes_known,
    )


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} GiB"


def _stamp(ns: int) -> str:
    dt = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.UTC)
    sec, nsec = divmod(ns, 1_000_000_000)
    return f"{dt:%b %d %Y %H:%M:%S}.{nsec:09d} ({sec}.{nsec:09d})"


def format_info(info: BagInfo) -> str:
    """Text in the layout of ``ros2 bag info`` plus per-topic frequency and size."""
    lines = []
    label = "Files:"
    for p in info.files:
        lines.append(f"{label:<19}{p.name}")
        label = ""
    duration = ((info.end_ns - info.start_ns) / 1e9) if info.start_ns is not None else 0.0
    lines += [
        f"{'Bag size:':<19}{_size(info.size)}",
        f"{'Storage id:':<19}{info.storage}",
        f"{'ROS Distro:':<19}{info.ros_distro}",
        f"{'Duration:':<19}{duration:.9f}s",
        f"{'Start:':<19}{_stamp(info.start_ns) if info.start_ns is not None else '-'}",
        f"{'End:':<19}{_stamp(info.end_ns) if info.end_ns is not None else '-'}",
        f"{'Messages:':<19}{info.message_count}",
        f"{'Compression:':<19}{', '.join(info.compression) or 'none'} (MCAP chunks)"
        + (f"; file/message: {info.metadata_compression}" if info.metadata_compression else ""),
    ]
    label = "Topic information:"
    width = max((len(t.name) for t in info.topics), default=0)
    for t in info.topics:
        hz = t.frequency_hz
        freq = f"{hz:.2f} Hz" if hz is not None else "-"
        size = _size(t.bytes) if info.sizes_known else "?"
        lines.append(
            f"{label:<19}Topic: {t.name:<{width}} | Type: {t.type} | Count: {t.count} | "
            f"Frequency: {freq} | Size: {size} | Serialization Format: {t.serialization_format}"
        )
        label = ""
    if not info.topics:
        lines.append(f"{label:<19}(none)")
    for p in info.problems:
        lines.append(f"{'Problem:':<19}{p}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bag_info", description="Show what a rosbag2/MCAP bag holds.")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--fast", action="store_true", help="use only the MCAP summary (no per-topic sizes)")
    p.add_argument("--reindex", action="store_true",
                   help="repair a bag directory or .mcap first (like ros2 bag reindex): rewrite files without an "
                   "intact summary (after SIGKILL or a full disk) and write metadata.yaml")
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    if args.reindex:
        try:
            for line in reindex(args.bag):
                print(f"reindex: {line}")
        except BagError as e:
            print(f"bag_info: {e}", file=sys.stderr)
            return 2
    try:
        info = collect(args.bag, fast=args.fast)
    except BagError as e:
        print(f"bag_info: {e}", file=sys.stderr)
        return 2
    print(format_info(info))
    if info.problems:
        print(f"bag_info: {args.bag} is damaged; the figures above cover the readable part", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
