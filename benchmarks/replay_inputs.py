"""Experiment 1's recorded solver inputs, for the benchmarks that replay them into the solver (not a test).

``benchmarks/solver.py`` (the node's step in-process), ``benchmarks/solver_node.py`` (the node as a process over
DDS) and ``benchmarks/load.py`` replay the same recording: per recorded ``/joint_states``, the sensor messages
stamped before it (``/ft_sensor/wrench``, ``/laser_distance/range``, ``/people/closest``,
``/contour/tangent``). Without a bag (``--bag``) the first run records ``--record-duration`` sim seconds of
experiment 1 in lockstep and later runs reuse it.
"""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
#: where the recording is kept between runs
INPUTS = ROOT / "output" / "benchmarks" / "solver_node_inputs"
JOINT_STATES = "/joint_states"
SENSORS = ("/ft_sensor/wrench", "/laser_distance/range", "/people/closest", "/contour/tangent")


def _env() -> dict[str, str]:
    """``benchmarks/bags.py``'s isolated domain (localhost discovery: never hear, or disturb, another run)."""
    from bags import _env as isolated

    env = isolated()
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    return env


def record_inputs(out: Path, duration: float) -> Path:
    """Experiment 1 in lockstep for ``duration`` sim seconds; the bag of it."""
    print(f"recording {duration:.0f} s of experiment 1 into {out.relative_to(ROOT)} (once) ...", flush=True)
    subprocess.run([str(VENV_BIN / "itasc-experiment"), "experiment1", "--lockstep", "--rtf", "0",
                    "--duration", str(duration), "--output", str(out)], env=_env(), check=True,
                   stdout=subprocess.DEVNULL)
    return out / "bag"


def input_options(parser, record_duration: float, process: bool = True) -> None:
    """The options of a benchmark that replays experiment 1's solver inputs: ``--bag``, ``--record-duration``
    (default ``record_duration`` sim seconds) and, into a solver process (``process``), ``--solver-cmd``."""
    parser.add_argument("--bag", type=Path, default=None, help="a bag with the solver's inputs")
    parser.add_argument("--record-duration", type=float, default=record_duration,
                        help="sim seconds of experiment 1 to record when there is no bag yet")
    if process:
        parser.add_argument("--solver-cmd", default=str(VENV_BIN / "itasc-solver"), help="the node's command")


def input_bag(args, inputs: Path) -> Path:
    """``--bag``, else the bag recorded in ``inputs`` (recorded now if there is none yet)."""
    bag = args.bag or inputs / "bag"
    return bag if bag.exists() else record_inputs(inputs, args.record_duration)


def stamp(data: bytes) -> float:
    """The header stamp of a CDR message whose first field is a std_msgs/Header."""
    if data[1] != 1:
        raise ValueError("not little-endian CDR")
    sec, nsec = struct.unpack_from("<iI", data, 4)
    return sec + 1e-9 * nsec


def load_periods(bag: Path) -> tuple[dict[str, str], list[tuple[bytes, list[tuple[str, bytes]]]]]:
    """The topics' types and, per recorded joint state, the sensor messages to send before it (those stamped
    before it not sent yet, in stamp order)."""
    from itasc_core.bag.storage import BagReader

    reader = BagReader(bag)
    types = {name: t.type for name, t in reader.topics().items() if name in (JOINT_STATES, *SENSORS)}
    if JOINT_STATES not in types:
        raise SystemExit(f"{bag}: no {JOINT_STATES}")
    states, sensors = [], []
    for m in reader.messages(set(types)):
        (states if m.topic == JOINT_STATES else sensors).append((stamp(m.data), m.topic, m.data))
    sensors.sort(key=lambda x: x[0])
    periods, i = [], 0
    for t, _, data in states:
        batch = []
        while i < len(sensors) and sensors[i][0] < t:
            batch.append(sensors[i][1:])
            i += 1
        periods.append((data, batch))
    return types, periods
