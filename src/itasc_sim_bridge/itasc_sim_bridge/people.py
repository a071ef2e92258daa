"""Scripted people walking around the cell, as PyBullet bodies.

docs/reference_task.md (people tracker) and experiment 1: persons who stand
or walk between the laser scanner and the robots. Each person is two legs
(cylinders hinged at the hip that swing in anti-phase with the gait, so a
scanner at shin height sees two separate legs that move like a real walker's),
a torso and a head (the sphere camera 1 is pointed at, loop c).

A scenario (``config/people/*.yaml``) lists the persons::

    duration: 60.0              # suggested run length [s]
    persons:
      - id: 1
        appear: 0.0             # [s] enters the scene (default 0)
        leave: end              # [s], or `end` (when the path ends), default never
        loop: false             # repeat the path (closed with a segment back to its start)
        heading: 1.57           # [rad] facing direction while it has never moved
        gait_frequency: 0.9     # [Hz] full gait cycles (two steps) per second
        leg_spacing: 0.22       # [m] between the leg axes, across the walking direction
        leg_radius: 0.06        # [m]
        hip_height: 0.90        # [m]
        torso: [0.40, 0.24, 0.55]   # width, depth, height [m]
        head_radius: 0.11       # [m]
        sway: 0.015             # [m] slow drift of the whole body about the path
        shirt_rgba: [0.2, 0.3, 0.8, 1.0]
        path:                   # waypoints: the first at `appear`; then `t` (arrival time) or `speed`
          - {xy: [-1.5, -2.0]}
          - {xy: [3.0, -2.0], speed: 1.0, pause: 2.0}   # `pause`: seconds standing there
          - {xy: [3.0, -1.0], t: 12.0}

Everything is deterministic given the seed (it draws each person's gait phase).
The pure part (:class:`PersonPath`, :func:`body_poses`) has no PyBullet state.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
import yaml

# Where absent people wait: far below the floor, outside every ray and the cameras' far plane.
_HIDDEN_Z = -100.0
SKIN_RGBA = (0.90, 0.62, 0.45, 1.0)


@dataclass
class PersonPath:
    """Piecewise-linear trajectory of a person's torso centre in the floor plane.

    ``times`` (K,) non-decreasing knot times [s], ``xy`` (K, 2) knot positions
    [m]; equal consecutive positions are pauses. With ``loop`` the path repeats
    with period ``times[-1] - times[0]`` (it must end where it starts).
    """

    times: np.ndarray
    xy: np.ndarray
    loop: bool = False
    heading0: float = 0.0
    _seg_heading: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        self.xy = np.asarray(self.xy, dtype=float).reshape(-1, 2)
        if len(self.times) != len(self.xy) or len(self.times) == 0:
            raise ValueError("path needs as many times as positions, at least one")
        if np.any(np.diff(self.times) < 0.0):
            raise ValueError("path times must not decrease")
        if self.loop and (len(self.times) < 2 or self.times[-1] <= self.times[0]):
            raise ValueError("a looping path needs a positive period")
        if self.loop and not np.allclose(self.xy[0], self.xy[-1]):
            raise ValueError("a looping path must end where it starts")
        d = np.diff(self.xy, axis=0)
        moving = np.hypot(d[:, 0], d[:, 1]) > 1e-9
        heading = np.arctan2(d[:, 1], d[:, 0])
        # pauses keep the heading of the walk that led there; leading pauses take the first walk's
        last = None
        for k in range(len(heading)):
            if moving[k]:
                last = heading[k]
            elif last is not None:
                heading[k] = last
        first = int(np.argmax(moving)) if np.any(moving) else len(heading)
        heading[:first] = heading[first] if first < len(heading) else self.heading0
        self._seg_heading = heading

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        """When the path ends (``inf`` for a loop)."""
        return math.inf if self.loop else float(self.times[-1])

    def headings(self, t: np.ndarray) -> np.ndarray:
        """Scripted heading [rad] at each time of ``t``: that of the walk in progress, or of the last one."""
        t = np.asarray(t, dtype=float)
        if len(self.times) == 1:
            return np.full(t.shape, self.heading0)
        if self.loop:
            t = self.times[0] + (t - self.times[0]) % (self.times[-1] - self.times[0])
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 2)
        return self._seg_heading[k]

    def gait(
        self, t: float, window: float = 0.5, turn_window: float = 1.0, samples: int = 41
    ) -> tuple[float, float]:
        """Body heading [rad] averaged over ``t +- turn_window/2``, walking speed [m/s] over ``t +- window/2``.

        People do not turn or stop instantly: the stride shrinks over about half
        a second and the body turns over about a second around a waypoint (the
        unwrapped heading is averaged, so turning round on the spot after a
        pause is gradual too), while the torso centre follows the scripted path
        exactly (it is the ground truth).
        """
        a, _, _ = self.state(t - 0.5 * window)
        b, _, _ = self.state(t + 0.5 * window)
        speed = float(np.hypot(*(b - a))) / window
        h = np.unwrap(self.headings(t + np.linspace(-0.5 * turn_window, 0.5 * turn_window, samples)))
        return float(np.mean(h)), speed

    def positions(self, t: np.ndarray) -> np.ndarray:
        """Torso ``(x, y)`` [m] at each time of ``t`` [s], shape ``t.shape + (2,)``: :meth:`state`'s
        position, vectorised."""
        t = np.asarray(t, dtype=float)
        times = self.times
        if len(times) == 1:
            return np.broadcast_to(self.xy[0], t.shape + (2,)).copy()
        if self.loop:
            t = np.where(t <= times[0], times[0], times[0] + (t - times[0]) % (times[-1] - times[0]))
        return np.stack([np.interp(t, times, self.xy[:, 0]), np.interp(t, times, self.xy[:, 1])], axis=-1)

    def state(self, t: float) -> tuple[np.ndarray, float, float]:
        """Torso ``(x, y)`` [m], heading [rad] and speed [m/s] at time ``t`` [s]."""
        times, xy = self.times, self.xy
        if len(times) == 1 or t <= times[0]:
            h = self._seg_heading[0] if len(self._seg_heading) else self.heading0
            return xy[0].copy(), float(h), 0.0
        if self.loop:
            t = times[0] + (t - times[0]) % (times[-1] - times[0])
        elif t >= times[-1]:
            return xy[-1].copy(), float(self._seg_heading[-1]), 0.0
        k = int(np.searchsorted(times, t, side="right")) - 1
        k = min(max(k, 0), len(times) - 2)
        dt = times[k + 1] - times[k]
        if dt <= 0.0:
            return xy[k + 1].copy(), float(self._seg_heading[k]), 0.0
        a = (t - times[k]) / dt
        pos = (1.0 - a) * xy[k] + a * xy[k + 1]
        speed = float(np.hypot(*(xy[k + 1] - xy[k]))) / dt
        return pos, float(self._seg_heading[k]), speed


@dataclass
class PersonSpec:
    """One scripted person: its path, when it is present and its body dimensions [m].

    ``sway`` [m] is the amplitude of a slow drift of the whole body about the
    scripted path (periods 4.3 s and 6.1 s): nobody stands perfectly still, and a
    person who did would look like part of the background to a per-beam model.
    """

    id: int
    path: PersonPath
    appear: float = 0.0
    leave: float = math.inf
    gait_frequency: float = 0.9
    leg_spacing: float = 0.22
    leg_radius: float = 0.06
    hip_height: float = 0.90
    torso: tuple[float, float, float] = (0.40, 0.24, 0.55)
    head_radius: float = 0.11
    sway: float = 0.015
    shirt_rgba: tuple[float, float, float, float] = (0.2, 0.3, 0.8, 1.0)
    trousers_rgba: tuple[float, float, float, float] = (0.15, 0.15, 0.2, 1.0)
    skin_rgba: tuple[float, float, float, float] = SKIN_RGBA

    def present(self, t: float) -> bool:
        return self.appear <= t < self.leave

    def head_height(self) -> float:
        """Height of the head's centre: hip, torso, a short neck, the head's radius."""
        return self.hip_height + self.torso[2] + 0.04 + self.head_radius


def _number(spec: Mapping[str, Any], key: str, default: float, where: str, positive: bool = True) -> float:
    v = spec.get(key, default)
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: '{key}' must be a number, got {v!r}") from None
    if not math.isfinite(v) or (positive and v <= 0.0):
        raise ValueError(f"{where}: '{key}' must be a {'positive ' if positive else ''}finite number, got {v}")
    return v


def _parse_path(
    waypoints: Sequence[Mapping[str, Any]], start: float, loop: bool, heading0: float, where: str
) -> PersonPath:
    if not waypoints:
        raise ValueError(f"{where}: 'path' needs at least one waypoint")
    times: list[float] = []
    xy: list[np.ndarray] = []
    last_speed = None
    for i, wp in enumerate(waypoints):
        w = f"{where} path[{i}]"
        try:
            q = np.asarray(wp["xy"], dtype=float)
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{w}: needs 'xy: [x, y]'") from None
        if q.shape != (2,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{w}: 'xy' must be two finite numbers")
        if i == 0:
            t = float(wp.get("t", start))
        elif "t" in wp:
            t = _number(wp, "t", 0.0, w, positive=False)
            if t < times[-1]:
                raise ValueError(f"{w}: arrival time {t} is before the previous waypoint's {times[-1]}")
        elif "speed" in wp:
            last_speed = _number(wp, "speed", 1.0, w)
            t = times[-1] + float(np.hypot(*(q - xy[-1]))) / last_speed
        else:
            raise ValueError(f"{w}: give 't' (arrival time) or 'speed' (m/s from the previous waypoint)")
        times.append(t)
        xy.append(q)
        if "pause" in wp:
            times.append(t + _number(wp, "pause", 0.0, w, positive=False))
            xy.append(q)
    if loop and not np.allclose(xy[0], xy[-1]):
        speed = last_speed or 1.0
        xy.append(xy[0])
        times.append(times[-1] + float(np.hypot(*(xy[0] - xy[-2]))) / speed)
    return PersonPath(np.array(times), np.array(xy), loop=loop, heading0=heading0)


def _rgba(spec: Mapping[str, Any], key: str, default: Sequence[float], where: str) -> tuple[float, ...]:
    v = spec.get(key, default)
    if len(v) != 4:
        raise ValueError(f"{where}: '{key}' must be 4 numbers (RGBA 0..1)")
    return tuple(float(c) for c in v)


@dataclass
class PeopleScenario:
    """The persons of one scripted scene and its suggested ``duration`` [s]."""

    persons: list[PersonSpec]
    duration: float = 60.0
    name: str = ""

    @classmethod
    def from_dict(cls, cfg: Mapping[str, Any], name: str = "") -> PeopleScenario:
        if not isinstance(cfg, Mapping) or not isinstance(cfg.get("persons"), list):
            raise ValueError(f"{name or 'scenario'}: needs a 'persons' list")
        persons = []
        for i, ps in enumerate(cfg["persons"]):
            where = f"{name} persons[{i}]"
            if "id" not in ps:
                raise ValueError(f"{where}: needs an integer 'id'")
            pid = int(ps["id"])
            appear = _number(ps, "appear", 0.0, where, positive=False)
            loop = bool(ps.get("loop", False))
            path = _parse_path(
                ps.get("path") or [], appear, loop, _number(ps, "heading", 0.0, where, False), where
            )
            leave = ps.get("leave")
            if leave == "end":
                leave = path.end
            elif leave is None:
                leave = math.inf
            else:
                leave = _number(ps, "leave", 0.0, where, positive=False)
            if leave <= appear:
                raise ValueError(f"{where}: leaves ({leave}) before it appears ({appear})")
            torso = ps.get("torso", (0.40, 0.24, 0.55))
            if len(torso) != 3 or min(float(v) for v in torso) <= 0.0:
                raise ValueError(f"{where}: 'torso' must be [width, depth, height], positive")
            persons.append(
                PersonSpec(
                    id=pid,
                    path=path,
                    appear=appear,
                    leave=leave,
                    gait_frequency=_number(ps, "gait_frequency", 0.9, where),
                    leg_spacing=_number(ps, "leg_spacing", 0.22, where),
                    leg_radius=_number(ps, "leg_radius", 0.06, where),
                    hip_height=_number(ps, "hip_height", 0.90, where),
                    torso=tuple(float(v) for v in torso),
                    head_radius=_number(ps, "head_radius", 0.11, where),
                    sway=_number(ps, "sway", 0.015, where, positive=False),
                    shirt_rgba=_rgba(ps, "shirt_rgba", (0.2, 0.3, 0.8, 1.0), where),
                    trousers_rgba=_rgba(ps, "trousers_rgba", (0.15, 0.15, 0.2, 1.0), where),
                    skin_rgba=_rgba(ps, "skin_rgba", SKIN_RGBA, where),
                )
            )
        ids = [ps.id for ps in persons]
        if len(set(ids)) != len(ids):
            raise ValueError(f"{name}: person ids must be unique, got {ids}")
        return cls(persons=persons, duration=_number(cfg, "duration", 60.0, name or "scenario"), name=name)

    @classmethod
    def from_yaml(cls, path: str | Path) -> PeopleScenario:
        """Read a scenario file; ``ValueError`` names the entry to fix."""
        path = Path(path)
        with open(path, encoding="utf-8") as f:
            cfg = yaml.safe_load(f)
        return cls.from_dict(cfg, name=str(path))


def resolve_scenario(path: str | Path) -> Path:
    """A scenario file: ``path`` itself if it exists, else that name in ``config/people/`` (``.yaml`` optional)."""
    path = Path(path)
    if path.is_file():
        return path
    from itasc_core.description.cell import find_config_dir

    folder = find_config_dir() / "people"
    for candidate in (folder / path.name, folder / f"{path.name}.yaml"):
        if candidate.is_file():
            return candidate
    known = ", ".join(sorted(q.stem for q in folder.glob("*.yaml")))
    raise FileNotFoundError(f"no people scenario {str(path)!r}; give a file or one of: {known}")


def leg_angle_amplitude(speed: float, gait_frequency: float, hip_height: float) -> float:
    """Swing amplitude [rad] of a leg about the hip.

    A gait cycle (two steps) advances ``speed / gait_frequency``, so one step is
    ``s = speed / (2 f)`` and each foot travels ``+-s/2`` about the hip:
    ``tan(amplitude) = s / (2 hip_height)``. Standing still gives 0.
    """
    return math.atan2(speed / (4.0 * gait_frequency), hip_height)


def body_poses(
    spec: PersonSpec, t: float, phase0: float, sway_phase: tuple[float, float] = (0.0, 0.0)
) -> dict[str, tuple[np.ndarray, tuple[float, float, float, float]]]:
    """World poses ``(position, quaternion xyzw)`` of the person's parts at time ``t``.

    Parts: ``leg_left``, ``leg_right`` (cylinders of length ``hip_height``
    hinged at the hip, swinging in anti-phase), ``torso`` (box) and ``head``
    (sphere). The pose is that of each part's centre. ``phase0`` [rad] is the
    gait's phase at t = 0, ``sway_phase`` [rad] the phases of the body's sway.
    """
    xy, _, _ = spec.path.state(t)
    if spec.sway > 0.0:
        xy = xy + spec.sway * np.array(
            [math.sin(2.0 * math.pi * t / 4.3 + sway_phase[0]), math.sin(2.0 * math.pi * t / 6.1 + sway_phase[1])]
        )
    heading, speed = spec.path.gait(t)
    c, s = math.cos(heading), math.sin(heading)
    forward = np.array([c, s])
    left = np.array([-s, c])
    h = spec.hip_height
    amp = leg_angle_amplitude(speed, spec.gait_frequency, h)
    swing = amp * math.sin(2.0 * math.pi * spec.gait_frequency * t + phase0)
    poses = {}
    for name, side, theta in (("leg_left", 1.0, swing), ("leg_right", -1.0, -swing)):
        hip = xy + side * 0.5 * spec.leg_spacing * left
        # theta > 0 puts the foot forward: the axis from foot to hip leans backwards
        centre_xy = hip + 0.5 * h * math.sin(theta) * forward
        centre = np.array([centre_xy[0], centre_xy[1], h - 0.5 * h * math.cos(theta)])
        poses[name] = (centre, p.getQuaternionFromEuler([0.0, -theta, heading]))
    q_body = p.getQuaternionFromEuler([0.0, 0.0, heading])
    poses["torso"] = (np.array([xy[0], xy[1], h + 0.5 * spec.torso[2]]), q_body)
    poses["head"] = (np.array([xy[0], xy[1], spec.head_height()]), q_body)
    return poses


class People:
    """The persons of a scenario as PyBullet bodies in ``client``.

    Body parts are static (mass 0) and are moved by :meth:`update`; persons
    who are not present wait far below the floor, out of every sensor's reach.
    """

    PARTS = ("leg_left", "leg_right", "torso", "head")

    def __init__(self, client: int, scenario: PeopleScenario, seed: int = 0) -> None:
        self.client = client
        self.scenario = scenario
        rng = np.random.default_rng(seed)
        self._phase0 = {ps.id: float(rng.uniform(0.0, 2.0 * math.pi)) for ps in scenario.persons}
        self._sway_phase = {
            ps.id: (float(rng.uniform(0.0, 2.0 * math.pi)), float(rng.uniform(0.0, 2.0 * math.pi)))
            for ps in scenario.persons
        }
        self._bodies: dict[int, dict[str, int]] = {}
        for ps in scenario.persons:
            self._bodies[ps.id] = self._create(ps)
        self.t: float | None = None
        self._present: list[int] = []
        self._heads = np.zeros((0, 3))
        self._torsos: dict[int, tuple[float, float]] = {}

    def _create(self, ps: PersonSpec) -> dict[str, int]:
        cid = self.client
        h = ps.hip_height
        shapes = {
            "leg_left": (
                p.createCollisionShape(p.GEOM_CYLINDER, radius=ps.leg_radius, height=h, physicsClientId=cid),
                p.createVisualShape(
                    p.GEOM_CYLINDER, radius=ps.leg_radius, length=h, rgbaColor=ps.trousers_rgba,
                    physicsClientId=cid,
                ),
            ),
            "torso": (
                p.createCollisionShape(
                    p.GEOM_BOX, halfExtents=[0.5 * ps.torso[1], 0.5 * ps.torso[0], 0.5 * ps.torso[2]],
                    physicsClientId=cid,
                ),
                p.createVisualShape(
                    p.GEOM_BOX, halfExtents=[0.5 * ps.torso[1], 0.5 * ps.torso[0], 0.5 * ps.torso[2]],
                    rgbaColor=ps.shirt_rgba, physicsClientId=cid,
                ),
            ),
            "head": (
                p.createCollisionShape(p.GEOM_SPHERE, radius=ps.head_radius, physicsClientId=cid),
                p.createVisualShape(
                    p.GEOM_SPHERE, radius=ps.head_radius, rgbaColor=ps.skin_rgba, physicsClientId=cid
                ),
            ),
        }
        shapes["leg_right"] = shapes["leg_left"]
        bodies = {}
        for i, part in enumerate(self.PARTS):
            col, vis = shapes[part]
            bodies[part] = p.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=col,
                baseVisualShapeIndex=vis,
                basePosition=[0.0, 0.0, _HIDDEN_Z - 2.0 * i],
                physicsClientId=cid,
            )
        return bodies

    @property
    def ids(self) -> list[int]:
        """All person ids of the scenario, in its order."""
        return [ps.id for ps in self.scenario.persons]

    def body_ids(self, person_id: int | None = None) -> dict[str, int] | list[int]:
        """PyBullet body ids: of one person's parts by name, or of every part of everyone."""
        if person_id is not None:
            return dict(self._bodies[person_id])
        return [b for parts in self._bodies.values() for b in parts.values()]

    def present(self, t: float) -> list[int]:
        """Ids of the persons present at time ``t`` [s], in scenario order."""
        return [ps.id for ps in self.scenario.persons if ps.present(t)]

    def update(self, t: float) -> None:
        """Pose every body for scenario time ``t`` [s]."""
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t}")
        heads = []
        self._present = []
        self._torsos = {}
        for ps in self.scenario.persons:
            bodies = self._bodies[ps.id]
            if ps.present(t):
                poses = body_poses(ps, t, self._phase0[ps.id], self._sway_phase[ps.id])
                for part, (pos, quat) in poses.items():
                    p.resetBasePositionAndOrientation(bodies[part], pos.tolist(), quat, physicsClientId=self.client)
                self._present.append(ps.id)
                heads.append(poses["head"][0])
                self._torsos[ps.id] = (float(poses["torso"][0][0]), float(poses["torso"][0][1]))
            elif self.t is None or ps.present(self.t):
                for i, part in enumerate(self.PARTS):
                    p.resetBasePositionAndOrientation(
                        bodies[part], [0.0, 0.0, _HIDDEN_Z - 2.0 * i], [0, 0, 0, 1], physicsClientId=self.client
                    )
        self.t = float(t)
        self._heads = np.array(heads).reshape(-1, 3)

    def head_positions(self) -> np.ndarray:
        """``(N, 3)`` world positions [m] of the heads of the persons present at the last update.

        Rows follow :meth:`present` at that time (``present_ids``).
        """
        return self._heads.copy()

    @property
    def present_ids(self) -> list[int]:
        """Ids of the persons present at the last :meth:`update`, the rows of :meth:`head_positions`."""
        return list(self._present)

    def torso_positions(self) -> dict[int, tuple[float, float]]:
        """Torso centre ``(x, y)`` [m] per present person at the last update: the tracker's ground truth."""
        return dict(self._torsos)


def load_nominal_cell(client: int) -> int:
    """Load the nominal cell URDF (both arms, tools) at the nominal posture; returns its body id.

    For headless scenes without the sim node (:func:`simulate_scans`, tests): the arms' bases
    are in the scan plane and the arm carries camera 1.
    """
    from itasc_core.description.cell import build_cell_urdf, joint_names, load_cell_config, nominal_posture
    from itasc_sim_bridge.bullet import load_urdf_text

    cfg = load_cell_config()
    body = load_urdf_text(client, build_cell_urdf(cfg))
    q = dict(zip(joint_names(cfg), nominal_posture(cfg), strict=True))
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        name = p.getJointInfo(body, j, physicsClientId=client)[1].decode()
        if name in q:
            p.resetJointState(body, j, q[name], physicsClientId=client)
    return body


def _scanner_pose_from_cell() -> np.ndarray:
    from itasc_core.description.cell import load_cell_config, pose_matrix

    spec = load_cell_config()["fixed_frames"]["laser_scanner"]
    if spec.get("parent", "world") != "world":
        raise ValueError("cell.yaml: laser_scanner must be a child of world")
    return pose_matrix(spec["xyz"], spec["rpy"])


@dataclass
class ScanRun:
    """Everything :func:`simulate_scan_run` recorded; ``simulate_scans`` returns its first four fields.

    ``leg_beams[k]`` maps each person present at scan ``k`` to the number of
    beams that hit one of its legs: 0 means the scanner could not see the person
    at all (hidden behind someone or something), which evaluation may want to
    treat differently from a miss in plain view.
    """

    times: np.ndarray
    ranges: np.ndarray
    scanner_params: dict
    ground_truth: list[dict[int, tuple[float, float]]]
    leg_beams: list[dict[int, int]]


def simulate_scan_run(
    scenario_path: str | Path,
    duration: float,
    rate: float = 25.0,
    seed: int = 0,
    env_cfg: Mapping[str, Any] | None = None,
    with_robots: bool = True,
    scanner_kwargs: Mapping[str, Any] | None = None,
) -> ScanRun:
    """Laser scans of a people scenario without ROS: ray-cast in a headless PyBullet world.

    The world holds the room of ``env_cfg`` (default ``config/environment.yaml``),
    the scenario's people and, with ``with_robots``, the cell's two arms at the
    nominal posture; the scanner sits where ``cell.yaml`` puts ``laser_scanner``
    (``scanner_kwargs`` override :class:`LaserScanner`'s defaults, e.g. ``noise_std``).
    Scan ``k`` is taken at ``k / rate`` [s], one ``rayTestBatch`` each.
    """
    from itasc_sim_bridge.environment import build_environment, load_environment_config
    from itasc_sim_bridge.sensors.laser_scanner import LaserScanner

    if not (duration > 0.0 and rate > 0.0) or not (math.isfinite(duration) and math.isfinite(rate)):
        raise ValueError(f"duration and rate must be positive and finite, got {duration}, {rate}")
    scenario = PeopleScenario.from_yaml(resolve_scenario(scenario_path))
    env_cfg = load_environment_config() if env_cfg is None else env_cfg
    client = p.connect(p.DIRECT)
    try:
        build_environment(client, env_cfg)
        if with_robots:
            load_nominal_cell(client)
        people = People(client, scenario, seed=seed)
        leg_owner = {
            body: pid
            for pid in people.ids
            for part, body in people.body_ids(pid).items()
            if part.startswith("leg")
        }
        scanner = LaserScanner(client, _scanner_pose_from_cell(), seed=seed, **dict(scanner_kwargs or {}))
        n = int(math.floor(duration * rate + 1e-9))
        times = np.arange(n) / rate
        ranges = np.empty((n, scanner.n_beams))
        truth: list[dict[int, tuple[float, float]]] = []
        leg_beams: list[dict[int, int]] = []
        for k, t in enumerate(times):
            people.update(float(t))
            ranges[k] = scanner.scan()
            truth.append(people.torso_positions())
            counts = dict.fromkeys(truth[-1], 0)
            for body in scanner.last_hit_bodies:
                pid = leg_owner.get(int(body))
                if pid is not None:
                    counts[pid] += 1
            leg_beams.append(counts)
        return ScanRun(times, ranges, scanner.params(), truth, leg_beams)
    finally:
        p.disconnect(client)


def simulate_scans(
    scenario_path: str | Path,
    duration: float,
    rate: float = 25.0,
    seed: int = 0,
    env_cfg: Mapping[str, Any] | None = None,
    with_robots: bool = True,
    scanner_kwargs: Mapping[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, dict, list[dict[int, tuple[float, float]]]]:
    """Laser scans of a people scenario with ground truth, for the tracker's offline tests.

    ``scenario_path`` is a file or a scenario name of ``config/people/``
    (``"crossing"``). See :func:`simulate_scan_run` for the world. Returns ``times`` (T,) [s]
    (``k / rate``), ``ranges`` (T, n_beams) [m] (``+inf`` = no return), the
    scanner's parameters (:meth:`LaserScanner.params`: the ``LaserScan`` fields,
    ``T_world_scanner``, ``scanner_pose`` = [x, y, z, yaw]) and the ground truth:
    per scan a dict person id -> torso centre ``(x, y)`` [m] in world of the
    persons present.
    """
    run = simulate_scan_run(scenario_path, duration, rate, seed, env_cfg, with_robots, scanner_kwargs)
    return run.times, run.ranges, run.scanner_params, run.ground_truth
