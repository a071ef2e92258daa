"""bag_info and play on bad input: a clear message, a non-zero exit, never a traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import LEG_TRACKER_DEMO

from itasc_core.bag.storage import BagWriter

VENV_BIN = Path(sys.executable).parent
DEMO = LEG_TRACKER_DEMO


def run(tool: str, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([str(VENV_BIN / tool), *args], capture_output=True, text=True, timeout=timeout)


def _small_bag(path: Path, n: int = 50) -> None:
    w = BagWriter(path, chunk_size=2048)
    w.add_topic("/chatter", "std_msgs/msg/String")
    for i in range(n):
        data = b"\x00\x01\x00\x00" + (6).to_bytes(4, "little") + f"msg{i:02d}".encode()[:5] + b"\x00"
        w.write("/chatter", data, 1_000_000_000 + i * 100_000_000, 1_000_000_000 + i * 100_000_000)
    w.close()


@pytest.mark.skipif(not DEMO.exists(), reason="shared leg_tracker_demo bag not present")
def test_info_on_the_shared_demo_bag():
    out = run("itasc-bag-info", str(DEMO))
    assert out.returncode == 0, out.stderr
    assert "Topic: /scan | Type: sensor_msgs/msg/LaserScan | Count: 1265" in out.stdout
    assert "Duration:          125.989004529s" in out.stdout
    assert "zstd" in out.stdout and "Frequency: 10.03 Hz" in out.stdout


def test_info_of_our_bag_and_of_damaged_ones(tmp_path):
    _small_bag(tmp_path / "bag")
    out = run("itasc-bag-info", str(tmp_path / "bag"))
    assert out.returncode == 0 and "Count: 50" in out.stdout and "Frequency: 10.00 Hz" in out.stdout

    data = (tmp_path / "bag" / "bag_0.mcap").read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.mcap").write_bytes(b"this is not a bag\n")
    (tmp_path / "nometa").mkdir()
    (tmp_path / "nometa" / "x_0.mcap").write_bytes(data)
    (tmp_path / "empty").mkdir()
    cases = {
        "cut.mcap": (3, "truncated"),
        "junk.mcap": (3, "not an MCAP file"),
        "nometa": (3, "has no metadata.yaml"),
        "empty": (2, "no readable .mcap"),
        "missing": (2, "does not exist"),
    }
    for name, (code, text) in cases.items():
        out = run("itasc-bag-info", str(tmp_path / name))
        assert out.returncode == code, (name, out.stdout, out.stderr)
        assert text in out.stdout + out.stderr, name
        assert "Traceback" not in out.stderr, name
    out = run("itasc-bag-info", str(tmp_path / "nometa"))
    assert "Count: 50" in out.stdout  # what is readable is still read


def test_play_and_record_refuse_bad_arguments_clearly(tmp_path):
    for args, text in [
        (["itasc-play", str(tmp_path / "missing")], "does not exist"),
        (["itasc-play", str(tmp_path), "--rate", "0"], "must be positive"),
        (["itasc-record", "-o", str(tmp_path / "x")], "say what to record"),
        (["itasc-record", "-o", str(tmp_path), "--all"], "exists already"),
        (["itasc-record", "-o", str(tmp_path / "y.mcap"), "--all", "-b", "1000"], "needs a bag directory"),
        (["itasc-record", "-o", str(tmp_path / "z"), "-e", "("], "bad regular expression"),
    ]:
        out = run(*args)
        assert out.returncode == 2, (args, out.stderr)
        assert text in out.stderr, (args, out.stderr)
        assert "Traceback" not in out.stderr


def test_a_sqlite3_bag_is_refused_with_the_reason(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "db3bag", version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        msg = store.types["std_msgs/msg/String"](data="hi")
        w.write(conn, 1, store.serialize_cdr(msg, "std_msgs/msg/String"))
    for tool in ("itasc-bag-info", "itasc-play"):
        out = run(tool, str(tmp_path / "db3bag"))
        assert out.returncode == 2 and "sqlite3" in out.stderr and "only mcap" in out.stderr, out.stderr
        assert "Traceback" not in out.stderr
