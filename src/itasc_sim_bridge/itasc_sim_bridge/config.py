"""The simulated cell's settings: one flat table of parameters.

The same names are the sim bridge node's ROS parameters (dotted names, as a
``--params-file`` YAML with nested mappings gives them) and the keys
:func:`load_sim_config` reads from ``config/sim.yaml``, so a :class:`Scene`
built without ROS (tests, benchmarks) runs exactly the configured cell.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from itasc_core.parameter_files import flatten

#: Every parameter with its default. Rates are in Hz of sim time; they must divide ``physics_rate``.
DEFAULTS: dict[str, Any] = {
    "physics_rate": 1000.0,
    "real_time_factor": 1.0,          # 0: as fast as possible
    "max_lag": 0.02,                  # wall seconds behind real time before the sim stops catching up
    "lockstep": False,                # each control period waits for the next command
    "lockstep_timeout": 1.0,          # wall seconds to wait for it
    "wait_for_subscribers": 0,        # before the first step: this many matched subscribers on each wait_for_topics
    "wait_for_topics": ["/joint_states", "/ft_sensor/wrench", "/laser_distance/range"],
    "wait_for_subscribers_timeout": 30.0,  # wall seconds; then start anyway (with a warning)
    # wall seconds after they matched: the publisher sees a reader before that reader has matched it, and
    # a best-effort sample sent in between is lost (the F/T sensor's first one, seen in a test)
    "wait_for_subscribers_settle": 0.5,
    "duration": 0.0,                  # sim seconds; 0: run until stopped
    "seed": 0,
    "lazy_cameras": True,             # render a camera only while someone subscribes to its image
    "async_cameras": True,            # render each camera in a process of its own
    "lockstep_camera_latency": 0.02,  # sim seconds from a frame's time to its publication in lockstep
    "command_timeout": 0.1,           # sim seconds without a command before the arms brake to rest
    "joint_names": [""],              # [""]: the contract names robot1_joint_1..robot2_joint_6
    "command_topics": ["/joint_velocity_controller/commands"],
    "acceleration_limits": [4.0, 4.0, 4.0, 8.0, 8.0, 10.0, 3.0, 3.0, 3.0, 6.0, 6.0, 8.0],
    "initial_posture": [0.0],         # [0.0]: the nominal posture of cell.yaml
    "cell_config": "",                # "": config/cell.yaml
    "workpiece_config": "",           # "": config/workpiece.yaml
    "environment_config": "",         # "": config/environment.yaml; "none": no room
    "people_scenario": "experiment1", # a name in config/people/, a path, or "none"
    "outages": [""],                  # "<sensor>:<start s>:<duration s>" in sim time; [""]: none
    "calibration.robot2_base": [0.0] * 6,   # true base = nominal * error [dx dy dz droll dpitch dyaw]
    "calibration.workpiece": [0.0] * 6,     # true workpiece frame = nominal * error
    "rates.joint_states": 250.0,
    "rates.clock": 250.0,
    "rates.ft_sensor": 250.0,
    "rates.laser_distance": 50.0,
    "rates.scan": 25.0,
    "rates.camera1": 10.0,
    "rates.camera2": 10.0,
    "rates.tf": 50.0,
    "rates.ground_truth_people": 25.0,
    "rates.diagnostics": 1.0,
    "ft.stiffness": 5000.0,
    "ft.friction": 0.02,
    "ft.bias": [0.0] * 6,
    "ft.noise_force_std": 0.0,
    "ft.noise_torque_std": 0.0,
    "laser_distance.range_min": 0.03,
    "laser_distance.range_max": 0.6,
    "laser_distance.noise_std": 0.0,
    "laser_distance.field_of_view": 0.002,
    "scan.n_beams": 361,
    "scan.fov_deg": 180.0,
    "scan.range_min": 0.05,
    "scan.range_max": 8.0,
    "scan.noise_std": 0.01,
    "scan.spurious_rate": 0.0,         # isolated false returns per scan (dust, mixed pixels, reflections)
    "scan.dropout_probability": 0.0,   # per beam: no echo
    "camera.width": 320,
    "camera.height": 240,
    "camera.fov_y_deg": 50.0,
    "camera.near": 0.02,
    "camera.far": 10.0,
    "camera.noise_std": 2.0,
}

#: Unit and meaning of each of :data:`DEFAULTS`, for ``--help`` (a test checks that every key has one).
DOCS: dict[str, tuple[str, str]] = {
    "physics_rate": ("Hz", "joint integration steps per sim second"),
    "real_time_factor": ("-", "sim seconds per wall second; 0: as fast as possible"),
    "max_lag": ("wall s", "behind real time by more, the sim runs on slower instead of catching up"),
    "lockstep": ("bool", "after each /joint_states wait for the next command"),
    "lockstep_timeout": ("wall s", "how long to wait for it before stepping on"),
    "wait_for_subscribers": ("count", "hold sim time 0 until each of wait_for_topics has this many subscribers "
                             "(and, in lockstep, each command topic a publisher)"),
    "wait_for_topics": ("topics", "the topics wait_for_subscribers counts on (the controller's inputs; a "
                        "sensor's processing node's too, for a run that does not depend on its start-up)"),
    "wait_for_subscribers_timeout": ("wall s", "then start anyway"),
    "wait_for_subscribers_settle": ("wall s", "after they matched, for the readers' side to match too"),
    "duration": ("s", "stop after this much sim time (0: until Ctrl-C); --duration overrides it"),
    "seed": ("-", "one seed for every noise stream"),
    "lazy_cameras": ("bool", "render a camera only while its image or camera_info has a subscriber"),
    "async_cameras": ("bool", "render each camera in a process of its own, beside the physics"),
    "lockstep_camera_latency": ("s", "in lockstep with async_cameras: a frame is published this much sim time "
                                     "after its own (it renders meanwhile); less than a camera period"),
    "command_timeout": ("s", "sim time without a good command before the arms brake to rest"),
    "joint_names": ("names", "command order and JointState names ([\"\"]: the contract's)"),
    "command_topics": ("topics", "one Float64MultiArray topic for all joints, or one per robot"),
    "acceleration_limits": ("rad/s^2", "per joint, robot 1 then robot 2"),
    "initial_posture": ("rad", "12 values ([0.0]: the nominal posture of config/cell.yaml)"),
    "cell_config": ("file", "the cell description (\"\": config/cell.yaml)"),
    "workpiece_config": ("file", "the workpiece (\"\": config/workpiece.yaml)"),
    "environment_config": ("file", "the room (\"\": config/environment.yaml, \"none\": empty)"),
    "people_scenario": ("name", "a scenario in config/people/, a path, or \"none\""),
    "outages": ("sensor:s:s", "\"<sensor>:<start>:<duration>\" (sim s): the sensor publishes nothing then; "
                "sensors as in rates.* (ft_sensor, laser_distance, scan, a camera); [\"\"]: none"),
    "calibration.robot2_base": ("m, rad", "[dx, dy, dz, droll, dpitch, dyaw]: true base = nominal * error"),
    "calibration.workpiece": ("m, rad", "[dx, dy, dz, droll, dpitch, dyaw]: true workpiece = nominal * error"),
    "rates.joint_states": ("Hz", "/joint_states; also the control period"),
    "rates.clock": ("Hz", "/clock"),
    "rates.ft_sensor": ("Hz", "/ft_sensor/wrench"),
    "rates.laser_distance": ("Hz", "/laser_distance/range"),
    "rates.scan": ("Hz", "/scan"),
    "rates.camera1": ("Hz", "/camera1/image_raw and camera_info"),
    "rates.camera2": ("Hz", "/camera2/image_raw and camera_info"),
    "rates.tf": ("Hz", "/tf"),
    "rates.ground_truth_people": ("Hz", "/sim/ground_truth/people"),
    "rates.diagnostics": ("Hz", "/diagnostics"),
    "ft.stiffness": ("N/m", "contact spring on the probe's penetration"),
    "ft.friction": ("-", "Coulomb coefficient along the sliding direction"),
    "ft.bias": ("N, N m", "constant offset [fx, fy, fz, tx, ty, tz]"),
    "ft.noise_force_std": ("N", "force noise"),
    "ft.noise_torque_std": ("N m", "torque noise"),
    "laser_distance.range_min": ("m", "shortest range"),
    "laser_distance.range_max": ("m", "longest range"),
    "laser_distance.noise_std": ("m", "range noise"),
    "laser_distance.field_of_view": ("rad", "spot size"),
    "scan.n_beams": ("beams", "per scan"),
    "scan.fov_deg": ("deg", "field of view"),
    "scan.range_min": ("m", "shortest range"),
    "scan.range_max": ("m", "longest range"),
    "scan.noise_std": ("m", "range noise"),
    "scan.spurious_rate": ("1/scan", "isolated false returns per scan (dust, mixed pixels, reflections)"),
    "scan.dropout_probability": ("probability", "per beam: no echo"),
    "camera.width": ("px", "image width, both cameras"),
    "camera.height": ("px", "image height"),
    "camera.fov_y_deg": ("deg", "vertical field of view"),
    "camera.near": ("m", "near clipping plane"),
    "camera.far": ("m", "far clipping plane"),
    "camera.noise_std": ("grey levels", "image noise"),
}


def parameter_table() -> dict[str, tuple[Any, str, str]]:
    """``name -> (default, unit, meaning)`` of every parameter of :data:`DEFAULTS`, for ``--help``."""
    return {k: (v, *DOCS[k]) for k, v in DEFAULTS.items()}


#: Rate keys and the topic each one drives.
RATE_KEYS = [k for k in DEFAULTS if k.startswith("rates.")]

#: Rate [Hz] of a camera the cell names beyond camera1 and camera2 (its ``rates.<camera>`` default).
CAMERA_RATE = 10.0
OPTICAL_SUFFIX = "_optical_frame"


@dataclass(frozen=True)
class Outage:
    """A sensor silent from ``start`` for ``duration`` seconds of sim time (the ``outages`` parameter)."""

    sensor: str
    start: float  # s of sim time
    duration: float  # s

    def covers(self, t: float) -> bool:
        """True while the sensor is silent: ``start <= t < start + duration`` (``t`` in s of sim time)."""
        return self.start <= t < self.start + self.duration


def parse_outages(entries: Sequence[Any], sensors: Iterable[str]) -> list[Outage]:
    """The ``outages`` parameter's entries ``"<sensor>:<start s>:<duration s>"`` as :class:`Outage`;
    ``""`` entries are none. ``sensors``: the names a cell can silence (its ``rates.<sensor>``).

    ``ValueError`` naming the entry: not three fields, a sensor not in ``sensors``, a start that is not
    a finite number >= 0 or a duration that is not a finite number > 0.
    """
    known = list(sensors)
    out = []
    for entry in entries:
        if entry == "":
            continue
        fields = entry.split(":") if isinstance(entry, str) else []
        if len(fields) != 3:
            raise ValueError(f"outages entry {entry!r}: expected \"<sensor>:<start s>:<duration s>\", "
                             "e.g. \"ft_sensor:12.5:1.0\"")
        sensor, start, duration = (f.strip() for f in fields)
        if sensor not in known:
            raise ValueError(f"outages entry {entry!r}: no sensor {sensor!r} in this cell "
                             f"(it has: {', '.join(known)})")
        try:
            t0, dt = float(start), float(duration)
        except ValueError:
            raise ValueError(f"outages entry {entry!r}: start and duration must be numbers of seconds") from None
        if not (math.isfinite(t0) and t0 >= 0.0):
            raise ValueError(f"outages entry {entry!r}: start must be >= 0 s of sim time, got {start}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"outages entry {entry!r}: duration must be > 0 s, got {duration}")
        out.append(Outage(sensor, t0, dt))
    return out


def cell_cameras(cell_cfg: Mapping[str, Any]) -> list[str]:
    """The cameras of a cell: one per frame ``<name>_optical_frame`` (tools, then fixed frames), by ``<name>``.

    Each publishes ``/<name>/image_raw`` and ``/<name>/camera_info`` at ``rates.<name>`` Hz.
    """
    frames = [*(cell_cfg.get("tools") or {}), *(cell_cfg.get("fixed_frames") or {})]
    return [f[: -len(OPTICAL_SUFFIX)] for f in frames if f.endswith(OPTICAL_SUFFIX) and len(f) > len(OPTICAL_SUFFIX)]


def camera_rates(cell_cfg: Mapping[str, Any]) -> dict[str, float]:
    """The parameters a cell adds to :data:`DEFAULTS`: ``rates.<camera>`` of its cameras not already there."""
    keys = (f"rates.{cam}" for cam in cell_cameras(cell_cfg))
    return {k: CAMERA_RATE for k in keys if k not in DEFAULTS}


def cell_parameters(cell_config: str) -> dict[str, float]:
    """:func:`camera_rates` of the cell the ``cell_config`` parameter names (``""``: config/cell.yaml)."""
    from itasc_core.description.cell import load_cell_config

    return camera_rates(load_cell_config(config_file(cell_config, "cell.yaml")))


def merge(values: Mapping[str, Any], extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """``DEFAULTS`` (and the ``extra`` defaults of a cell, :func:`cell_parameters`) overridden by ``values``;
    unknown keys and wrong types raise ``ValueError``."""
    defaults = {**DEFAULTS, **(extra or {})}
    cfg = dict(defaults)
    for k, v in values.items():
        if k not in defaults:
            raise ValueError(f"unknown sim parameter {k!r} (known: {', '.join(sorted(defaults))})")
        d = defaults[k]
        if isinstance(d, bool):
            if not isinstance(v, bool):
                raise ValueError(f"sim parameter {k!r} must be true or false, got {v!r}")
        elif isinstance(d, (int, float)):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"sim parameter {k!r} must be a number, got {v!r}")
            v = type(d)(v) if isinstance(d, float) or float(v).is_integer() else v
        elif isinstance(d, list):
            if not isinstance(v, (list, tuple)):
                raise ValueError(f"sim parameter {k!r} must be a list, got {v!r}")
            v = list(v)
        cfg[k] = v
    return cfg


def load_sim_config(path: str | Path | None = None, node_name: str = "sim_bridge") -> dict[str, Any]:
    """Read the ``ros__parameters`` of ``node_name`` (or ``/**``) from a ROS 2 parameter file."""
    if path is None:
        from itasc_core.description.cell import find_config_dir

        path = find_config_dir() / "sim.yaml"
    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f) or {}
    for key in (node_name, f"/{node_name}", "/**"):
        if key in doc and "ros__parameters" in doc[key]:
            values = flatten(doc[key]["ros__parameters"])
            return merge(values, cell_parameters(str(values.get("cell_config", DEFAULTS["cell_config"]))))
    raise ValueError(f"{path}: no '{node_name}: ros__parameters:' section")


def config_file(value: str, default_name: str, subdir: str = "") -> Path | None:
    """Resolve a file parameter: ``""`` = the project's default, ``"none"`` = none, a bare name in ``subdir``."""
    from itasc_core.description.cell import find_config_dir

    if value.lower() == "none":
        return None
    base = find_config_dir() / subdir if subdir else find_config_dir()
    if value == "":
        return base / default_name
    path = Path(value)
    if path.is_file():
        return path
    for cand in (base / value, base / f"{value}.yaml"):
        if cand.is_file():
            return cand
    raise FileNotFoundError(f"cannot find {value!r} (looked in {base} too)")
