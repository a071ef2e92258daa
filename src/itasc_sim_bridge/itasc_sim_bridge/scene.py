"""The simulated robot cell as a PyBullet world, usable without ROS.

:class:`Scene` loads the *true* cell URDF (``build_cell_urdf`` with the
calibration errors of ``config/sim.yaml``) into a DIRECT-mode PyBullet client,
adds the workpiece plate (a concave triangle mesh carried by robot 1), the room
and the people, and owns the sensors. Each part is there only if the cell
description (``cell_config``) has its frame: the workpiece (``workpiece``), the
F/T sensor on its probe (``ft_sensor`` and ``probe``), the laser distance sensor
(``laser_distance``), the laser scanner (``laser_scanner``) and one camera per
``<name>_optical_frame``. Time advances in physics steps of
``1 / physics_rate`` (1 kHz): each step integrates the commanded joint
velocities (:mod:`itasc_sim_bridge.robots`).

PyBullet is synchronised lazily: joint states, the plate's pose and the people
are written into it only when a sensor, a frame query or a render needs the
geometry. All the cell's sensors are static functions of the geometry at the
instant they sample (the contact is a spring, the arms are stiff), so this
gives the same readings as synchronising every millisecond, at a fraction of
the cost.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p

from itasc_core.description.cell import (
    CellErrors,
    build_cell_urdf,
    joint_names,
    load_cell_config,
    nominal_posture,
)
from itasc_sim_bridge.bullet import load_urdf_text
from itasc_sim_bridge.config import DEFAULTS, camera_rates, cell_cameras, config_file, merge
from itasc_sim_bridge.robots import JointLimits, VelocityControlledJoints, solve_frame_ik
from itasc_sim_bridge.sensors.ft_sensor import FTSensor
from itasc_sim_bridge.sensors.laser_distance import LaserDistance
from itasc_sim_bridge.workpiece import Workpiece, plate_mesh

# seed offsets: each sensor gets its own noise stream from the one `seed` parameter
_SEED_FT, _SEED_LASER, _SEED_SCAN, _SEED_CAM1, _SEED_CAM2, _SEED_PEOPLE = range(6)


def _camera_seed(i: int) -> int:
    """Seed offset of the cell's ``i``-th camera: the first two as ever, further ones after the people's."""
    return _SEED_CAM1 + i if i < 2 else _SEED_PEOPLE + i - 1


def _matrix(pos: Sequence[float], quat: Sequence[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    T[:3, 3] = pos
    return T


class Scene:
    """The true cell: robots, workpiece, room, people and sensors (no ROS).

    ``params`` are the sim parameters (:data:`itasc_sim_bridge.config.DEFAULTS`
    names); ``people``, ``environment`` and ``cameras`` switch those parts
    off for tests that do not need them. Parts the cell does not describe are
    ``None`` (:attr:`workpiece`, :attr:`ft`, :attr:`laser`, :attr:`scanner`);
    :attr:`cameras` holds the cell's cameras by name.
    """

    def __init__(
        self,
        params: Mapping[str, Any] | None = None,
        *,
        people: bool = True,
        environment: bool = True,
        cameras: bool = True,
    ):
        params = dict(params or {})
        self.cell_cfg = load_cell_config(
            config_file(str(params.get("cell_config", DEFAULTS["cell_config"])), "cell.yaml")
        )
        self.camera_names = cell_cameras(self.cell_cfg)
        self.params = merge(params, camera_rates(self.cell_cfg))
        prm = self.params
        self.dt = 1.0 / float(prm["physics_rate"])
        self.step_count = 0
        self.errors = CellErrors(
            robot2_base=tuple(float(v) for v in prm["calibration.robot2_base"]),
            workpiece=tuple(float(v) for v in prm["calibration.workpiece"]),
        )
        self._check_calibration()
        self.true_urdf = build_cell_urdf(self.cell_cfg, self.errors)
        self.joint_names = joint_names(self.cell_cfg)

        self._dirty = True
        self._poses: dict = {}
        self._people_t: float | None = None
        self.people = None
        self.workpiece: Workpiece | None = None
        self.workpiece_body: int | None = None
        self.client = p.connect(p.DIRECT)
        try:
            self._load_cell()
            if self.has_frame("workpiece"):
                self._load_workpiece(config_file(prm["workpiece_config"], "workpiece.yaml"))
            # the published description carries the plate's bounds: robot 1 lowers it through the
            # people scanner's plane, and the tracker's robot mask must not take it for a person
            carried = None if self.workpiece is None else {"workpiece": self.workpiece.bounding_cylinder()}
            self.nominal_urdf = build_cell_urdf(self.cell_cfg, carried=carried)
            self.environment_ids: list[int] = []
            env_path = config_file(prm["environment_config"], "environment.yaml")
            if environment and env_path is not None:
                from itasc_sim_bridge.environment import build_environment, load_environment_config

                self.environment_ids = build_environment(self.client, load_environment_config(env_path))
            scen_path = config_file(prm["people_scenario"], "", "people") if prm["people_scenario"] else None
            if people and scen_path is not None:
                from itasc_sim_bridge.people import People, PeopleScenario

                self.people = People(
                    self.client, PeopleScenario.from_yaml(scen_path), seed=int(prm["seed"]) * 10 + _SEED_PEOPLE
                )
            self._make_sensors(cameras)
        except BaseException:
            p.disconnect(self.client)
            raise
        self.sync(people=True)

    # --- construction -----------------------------------------------------------------
    def has_frame(self, name: str) -> bool:
        """Whether the cell description has a tool or fixed frame ``name`` (a part of the cell)."""
        return name in (self.cell_cfg.get("tools") or {}) or name in (self.cell_cfg.get("fixed_frames") or {})

    def _check_calibration(self) -> None:
        """Refuse calibration errors for parts the cell does not have: they would silently do nothing."""
        for key, part, present in (("robot2_base", "robot 2", "robot2" in self.cell_cfg["robots"]),
                                   ("workpiece", "workpiece", self.has_frame("workpiece"))):
            if not present and any(float(v) != 0.0 for v in self.params[f"calibration.{key}"]):
                raise ValueError(f"calibration.{key} is set but the cell has no {part}: set it to zeros")

    def _load_cell(self) -> None:
        prm = self.params
        self.body = load_urdf_text(self.client, self.true_urdf)
        self.link_index: dict[str, int] = {"world": -1}
        self.link_parent: dict[str, str] = {}
        self.fixed_link: dict[str, bool] = {}
        joint_index: dict[str, int] = {}
        lower, upper, vmax = {}, {}, {}
        names = ["world"]
        for j in range(p.getNumJoints(self.body, physicsClientId=self.client)):
            info = p.getJointInfo(self.body, j, physicsClientId=self.client)
            jname, link = info[1].decode(), info[12].decode()
            names.append(link)
            self.link_index[link] = j
            self.link_parent[link] = names[info[16] + 1]
            self.fixed_link[link] = info[2] == p.JOINT_FIXED
            joint_index[jname] = j
            lower[jname], upper[jname], vmax[jname] = info[8], info[9], info[11]
        missing = [n for n in self.joint_names if n not in joint_index]
        if missing:
            raise ValueError(f"cell URDF lacks joints {missing}")
        self._pb_joints = [joint_index[n] for n in self.joint_names]
        self._links = [i for i in self.link_index.values() if i >= 0]
        acc = np.asarray(prm["acceleration_limits"], dtype=float)
        if acc.shape != (len(self.joint_names),):
            raise ValueError(f"acceleration_limits needs {len(self.joint_names)} values, got {acc.size}")
        self.limits = JointLimits(
            np.array([lower[n] for n in self.joint_names]),
            np.array([upper[n] for n in self.joint_names]),
            np.array([vmax[n] for n in self.joint_names]),
            acc,
        )
        q0 = np.asarray(prm["initial_posture"], dtype=float)
        if q0.size == 1:
            q0 = nominal_posture(self.cell_cfg)
        self.joints = VelocityControlledJoints(self.limits, q0, self.dt, float(prm["command_timeout"]))

    def _load_workpiece(self, path: Path | None) -> None:
        if path is None:
            raise ValueError("workpiece_config cannot be 'none': the cell needs its workpiece")
        self.workpiece = Workpiece.from_yaml(path)
        verts, normals, idx = plate_mesh(self.workpiece)
        col = p.createCollisionShape(
            p.GEOM_MESH, vertices=verts.tolist(), indices=idx.tolist(),
            flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=self.client,
        )
        vis = p.createVisualShape(
            p.GEOM_MESH, vertices=verts.tolist(), indices=idx.tolist(), normals=normals.tolist(),
            rgbaColor=list(self.workpiece.rgba), physicsClientId=self.client,
        )
        self.workpiece_body = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis, physicsClientId=self.client
        )

    def _make_sensors(self, cameras: bool) -> None:
        prm = self.params
        seed = int(prm["seed"]) * 10
        self.ft: FTSensor | None = None
        self.probe_radius: float | None = None
        if self.has_frame("probe") or self.has_frame("ft_sensor"):
            missing = [n for n in ("probe", "ft_sensor", "workpiece") if not self.has_frame(n)]
            if missing or "probe" not in self.cell_cfg:
                raise ValueError("the F/T sensor needs the frames probe, ft_sensor and workpiece (the contact it "
                                 f"measures) and a 'probe' section; the cell lacks {missing or ['probe section']}")
            probe = self.cell_cfg["probe"]
            self.probe_radius = float(probe["radius"])
            self.ft = FTSensor(
                self.workpiece.contour, self.workpiece.thickness, self.probe_radius,
                float(probe["mass"]), probe["com"],
                stiffness=float(prm["ft.stiffness"]), friction=float(prm["ft.friction"]),
                bias=prm["ft.bias"], noise_force_std=float(prm["ft.noise_force_std"]),
                noise_torque_std=float(prm["ft.noise_torque_std"]), seed=seed + _SEED_FT,
            )
        self.laser: LaserDistance | None = None
        if self.has_frame("laser_distance"):
            self.laser = LaserDistance(
                self.client, float(prm["laser_distance.range_min"]), float(prm["laser_distance.range_max"]),
                float(prm["laser_distance.noise_std"]), seed + _SEED_LASER,
                float(prm["laser_distance.field_of_view"]),
            )
        self.scanner = None
        if self.has_frame("laser_scanner"):
            from itasc_sim_bridge.sensors.laser_scanner import LaserScanner

            self.scanner = LaserScanner(
                self.client, self.frame_pose_static("laser_scanner"), n_beams=int(prm["scan.n_beams"]),
                fov=np.deg2rad(float(prm["scan.fov_deg"])), range_min=float(prm["scan.range_min"]),
                range_max=float(prm["scan.range_max"]), noise_std=float(prm["scan.noise_std"]),
                seed=seed + _SEED_SCAN, spurious_rate=float(prm["scan.spurious_rate"]),
                dropout_probability=float(prm["scan.dropout_probability"]),
            )
        self.cameras: dict[str, Any] = {}
        if cameras:
            from itasc_sim_bridge.sensors.camera import Camera

            for i, name in enumerate(self.camera_names):
                self.cameras[name] = Camera(
                    self.client, int(prm["camera.width"]), int(prm["camera.height"]),
                    float(prm["camera.fov_y_deg"]), float(prm["camera.near"]), float(prm["camera.far"]),
                    noise_std=float(prm["camera.noise_std"]), seed=seed + _camera_seed(i),
                )

    def frame_pose_static(self, name: str) -> np.ndarray:
        """Pose of a frame fixed in the world (valid before the first sync)."""
        self.sync()
        return self.frame_pose(name)

    # --- time ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Sim time [s]: an integer count of physics steps, so rates never drift."""
        return self.step_count * self.dt

    def command(self, qdot: np.ndarray, indices: Sequence[int] | None = None) -> None:
        """Joint velocity command [rad/s] (contract order, or for ``indices``); ``ValueError`` if bad."""
        self.joints.command(qdot, self.time, indices)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps."""
        for _ in range(n):
            self.step_count += 1
            self.joints.step(self.time)
        self._dirty = True

    # --- synchronisation and frames -------------------------------------------------------
    def sync(self, people: bool = False) -> None:
        """Write the joints and the plate (and the people, for the sensors that can see them)."""
        if self._dirty:
            # one call for all joints: 6x cheaper than a resetJointState each, and this runs at 250 Hz
            p.resetJointStatesMultiDof(
                self.body, self._pb_joints, [[q] for q in self.joints.q], [[v] for v in self.joints.qdot],
                physicsClientId=self.client,
            )
            states = p.getLinkStates(
                self.body, self._links, computeForwardKinematics=1, physicsClientId=self.client
            )
            # matrices are built on demand: most syncs need only a few frames
            self._raw_states = dict(zip(self._links, states, strict=True))
            self._poses = {}
            if self.workpiece_body is not None:
                st = self._raw_states[self.link_index["workpiece"]]
                p.resetBasePositionAndOrientation(self.workpiece_body, st[4], st[5], physicsClientId=self.client)
            self._dirty = False
        if people and self.people is not None and self._people_t != self.time:
            self.people.update(self.time)
            self._people_t = self.time

    def frame_pose(self, name: str) -> np.ndarray:
        """True pose (4x4) of a cell frame (a URDF link) in ``world``."""
        self.sync()
        if name == "world":
            return np.eye(4)
        try:
            i = self.link_index[name]
        except KeyError:
            raise KeyError(f"no frame {name!r} in the cell") from None
        T = self._poses.get(i)
        if T is None:
            st = self._raw_states[i]
            T = self._poses[i] = _matrix(st[4], st[5])
        return T.copy()

    def frames(self) -> list[tuple[str, str, bool]]:
        """``(parent, child, fixed)`` for every link of the cell's tree."""
        return [(self.link_parent[c], c, self.fixed_link[c]) for c in self.link_parent]

    def relative_pose(self, parent: str, child: str) -> np.ndarray:
        """``T_parent_child`` from the true world poses."""
        return np.linalg.inv(self.frame_pose(parent)) @ self.frame_pose(child)

    # --- sensors ------------------------------------------------------------------------------
    def _sensor(self, sensor: Any, what: str) -> Any:
        """``sensor``, or ``LookupError`` saying the cell has no ``what``."""
        if sensor is None:
            raise LookupError(f"the cell ({self.params['cell_config'] or 'cell.yaml'}) has no {what}")
        return sensor

    def ft_wrench(self) -> np.ndarray:
        """The F/T reading ``[f, tau]`` in ``ft_sensor`` (see :mod:`sensors.ft_sensor`)."""
        return self._sensor(self.ft, "F/T sensor").measure(
            self.time, self.frame_pose("ft_sensor"), self.frame_pose("probe"), self.frame_pose("workpiece")
        )

    def laser_range(self) -> float:
        """The laser distance reading [m] (``inf``: no return)."""
        laser = self._sensor(self.laser, "laser distance sensor")
        self.sync(people=True)
        return laser.measure(self.frame_pose("laser_distance"))

    def scan(self) -> np.ndarray:
        """One laser scan (ranges, ``inf``: no return)."""
        scanner = self._sensor(self.scanner, "laser scanner")
        self.sync(people=True)
        return scanner.scan()

    def render(self, camera: str) -> np.ndarray:
        """``(H, W, 3)`` uint8 rgb image of one of :attr:`cameras` (``camera1``, ``camera2`` in the paper's cell)."""
        self.sync(people=True)
        return self.cameras[camera].render(self.frame_pose(f"{camera}_optical_frame"))

    def head_positions(self) -> np.ndarray:
        """``(N, 3)`` true head positions of the people present (empty without people)."""
        self.sync(people=True)
        return self.people.head_positions() if self.people is not None else np.zeros((0, 3))

    # --- test hooks -------------------------------------------------------------------------
    def set_joint_positions(self, q: np.ndarray, slide: bool = False) -> None:
        """Put the arms at ``q`` (contract order) at rest.

        ``slide``: the F/T sensor takes the jump as motion since its last
        reading (for friction tests); otherwise it is no motion at all.
        """
        q = np.asarray(q, dtype=float)
        if q.shape != (len(self.joint_names),):
            raise ValueError(f"need {len(self.joint_names)} joint values")
        self.joints.reset(q)
        if not slide and self.ft is not None:
            self.ft.forget_motion()
        self._dirty = True

    def pose_frame(self, frame: str, T_world_target: np.ndarray, robot: str, slide: bool = False) -> np.ndarray:
        """Move ``robot``'s joints (IK on the true URDF) so that ``frame`` is at ``T_world_target``."""
        prefix = self.cell_cfg["robots"][robot]["prefix"]
        moving = [n for n in self.joint_names if n.startswith(prefix)]
        # from the nominal posture: the solution nearest the working pose, not a wound-up one
        q0 = self.joints.q.copy()
        sel = [self.joint_names.index(n) for n in moving]
        q0[sel] = nominal_posture(self.cell_cfg)[sel]
        q = solve_frame_ik(self.true_urdf, frame, T_world_target, self.joint_names, q0, moving)
        self.set_joint_positions(q, slide)
        if np.abs(self.frame_pose(frame) - T_world_target).max() > 1e-5:
            raise ValueError(f"cannot pose {frame!r} there within the joint limits")
        return q

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        if self.client is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def __enter__(self) -> Scene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["Scene", "DEFAULTS"]
