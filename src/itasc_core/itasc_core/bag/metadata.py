"""rosbag2's ``metadata.yaml`` (version 9, Jazzy) and the ``rosbag2`` MCAP metadata record.

``ros2 bag play DIR`` needs ``DIR/metadata.yaml`` with a top-level key
``rosbag2_bagfile_information``; each MCAP file rosbag2 closes also carries
the same mapping (without that key) as the ``serialized_metadata`` entry of a
metadata record named ``rosbag2``. Older versions (4..8) are read too:
their ``offered_qos_profiles`` is a YAML string with integer policies.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .qos import QosProfile, profile_to_yaml, profiles_from_yaml

METADATA_FILENAME = "metadata.yaml"
METADATA_VERSION = 9
METADATA_RECORD_NAME = "rosbag2"


class MetadataError(ValueError):
    """metadata.yaml is missing or cannot be understood."""


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str = "cdr"
    offered_qos_profiles: list[QosProfile] = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0


@dataclass
class FileInfo:
    path: str
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0


@dataclass
class BagMetadata:
    storage_identifier: str = "mcap"
    starting_time_ns: int = 0
    duration_ns: int = 0
    message_count: int = 0
    topics: list[TopicInfo] = field(default_factory=list)
    compression_format: str = ""
    compression_mode: str = ""
    relative_file_paths: list[str] = field(default_factory=list)
    files: list[FileInfo] = field(default_factory=list)
    custom_data: dict[str, str] | None = None
    ros_distro: str = "jazzy"
    version: int = METADATA_VERSION


def metadata_to_dict(meta: BagMetadata) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping, keys in rosbag2's order."""
    return {
        "version": METADATA_VERSION,
        "storage_identifier": meta.storage_identifier,
        "duration": {"nanoseconds": int(meta.duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(meta.starting_time_ns)},
        "message_count": int(meta.message_count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [profile_to_yaml(p) for p in t.offered_qos_profiles],
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": int(t.message_count),
            }
            for t in meta.topics
        ],
        "compression_format": meta.compression_format,
        "compression_mode": meta.compression_mode,
        "relative_file_paths": list(meta.relative_file_paths),
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": int(f.starting_time_ns)},
                "duration": {"nanoseconds": int(f.duration_ns)},
                "message_count": int(f.message_count),
            }
            for f in meta.files
        ],
        "custom_data": dict(meta.custom_data) if meta.custom_data else None,
        "ros_distro": meta.ros_distro,
    }


def serialized_metadata(meta: BagMetadata) -> str:
    """The text of the ``serialized_metadata`` key of the ``rosbag2`` MCAP metadata record."""
    return yaml.safe_dump(metadata_to_dict(meta), sort_keys=False, default_flow_style=False)


def write_metadata_yaml(bag_dir: Path, meta: BagMetadata) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (a reader never sees half a file)."""
    path = Path(bag_dir) / METADATA_FILENAME
    tmp = path.with_suffix(".yaml.tmp")
    text = yaml.safe_dump(
        {"rosbag2_bagfile_information": metadata_to_dict(meta)}, sort_keys=False, default_flow_style=False
    )
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
    tmp.replace(path)
    return path


def _ns(node: Any, key: str) -> int:
    if isinstance(node, dict):
        return int(node.get(key, 0) or 0)
    return 0


def metadata_from_dict(info: dict[str, Any]) -> BagMetadata:
    """Parse a ``rosbag2_bagfile_information`` mapping (versions 4..9); MetadataError if malformed."""
    if not isinstance(info, dict):
        raise MetadataError("rosbag2_bagfile_information is not a mapping")
    try:
        version = int(info.get("version", 0))
        topics = []
        for entry in info.get("topics_with_message_count") or []:
            tm = entry["topic_metadata"]
            topics.append(
                TopicInfo(
                    name=str(tm["name"]),
                    type=str(tm["type"]),
                    serialization_format=str(tm.get("serialization_format", "cdr")),
                    offered_qos_profiles=profiles_from_yaml(tm.get("offered_qos_profiles", [])),
                    type_description_hash=str(tm.get("type_description_hash", "") or ""),
                    message_count=int(entry.get("message_count", 0)),
                )
            )
        files = [
            FileInfo(
                path=str(f["path"]),
                starting_time_ns=_ns(f.get("starting_time"), "nanoseconds_since_epoch"),
                duration_ns=_ns(f.get("duration"), "nanoseconds"),
                message_count=int(f.get("message_count", 0)),
            )
            for f in info.get("files") or []
        ]
        custom = info.get("custom_data")
        return BagMetadata(
            storage_identifier=str(info.get("storage_identifier", "")),
            starting_time_ns=_ns(info.get("starting_time"), "nanoseconds_since_epoch"),
            duration_ns=_ns(info.get("duration"), "nanoseconds"),
            message_count=int(info.get("message_count", 0)),
            topics=topics,
            compression_format=str(info.get("compression_format", "") or ""),
            compression_mode=str(info.get("compression_mode", "") or ""),
            relative_file_paths=[str(p) for p in info.get("relative_file_paths") or []],
            files=files,
            custom_data={str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else None,
            ros_distro=str(info.get("ros_distro", "") or ""),
            version=version,
        )
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise MetadataError(f"malformed bag metadata: {e!r}") from e


def read_metadata_yaml(bag_dir: Path) -> BagMetadata:
    """Read ``bag_dir/metadata.yaml``; MetadataError says what is wrong."""
    path = Path(bag_dir) / METADATA_FILENAME
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as e:
        raise MetadataError(f"{bag_dir} has no {METADATA_FILENAME}") from e
    except OSError as e:
        raise MetadataError(f"cannot read {path}: {e.strerror}") from e
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise MetadataError(f"{path} is not valid YAML: {e}") from e
    if not isinstance(doc, dict) or "rosbag2_bagfile_information" not in doc:
        raise MetadataError(f"{path} has no rosbag2_bagfile_information")
    return metadata_from_dict(doc["rosbag2_bagfile_information"])
