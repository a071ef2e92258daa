"""The robot cell's URDF, built from the arm URDFs and ``config/cell.yaml``.

One source of truth (docs/reference_task.md, the cell): the simulated cell loads the
URDF built here with its calibration errors applied, the solver loads the
nominal one, and the sim publishes the nominal one on ``/robot_description``
as a real cell would.

The arm files in ``urdf/`` use unprefixed names (``base_link``, ``joint_1``,
``tool0``); :func:`build_cell_urdf` prefixes them per robot and attaches each
base to ``world`` at its configured pose, then adds the tool and fixed frames.
"""

from __future__ import annotations

import copy
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

URDF_DIR = Path(str(resources.files("itasc_core.description") / "urdf"))


def find_config_dir() -> Path:
    """The project's ``config/`` folder.

    Looked up from ``ITASC_CONFIG_DIR``, then upwards from this file (a
    source checkout or an editable install), then the installed share folder.
    """
    import os

    env = os.environ.get("ITASC_CONFIG_DIR")
    if env:
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        if (parent / "config" / "cell.yaml").is_file():
            return parent / "config"
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("itasc_core")) / "config"
        if (share / "cell.yaml").is_file():
            return share
    except Exception:  # noqa: BLE001 - ament index absent or package not registered
        pass
    raise FileNotFoundError(
        "cannot find config/cell.yaml: set ITASC_CONFIG_DIR to the project's config folder"
    )


def load_cell_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read ``cell.yaml`` (default: the project's) into a dict."""
    path = Path(path) if path is not None else find_config_dir() / "cell.yaml"
    with open(path, encoding="utf-8") as f:
        cfg = yaml.safe_load(f)
    if not isinstance(cfg, dict) or "robots" not in cfg:
        raise ValueError(f"{path}: not a cell description (no 'robots' key)")
    return cfg


def pose_matrix(xyz: Any, rpy: Any) -> np.ndarray:
    """4x4 homogeneous transform from URDF ``xyz`` and ``rpy`` (R = Rz Ry Rx)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = np.asarray(xyz, dtype=float)
    return T


def matrix_to_xyz_rpy(T: np.ndarray) -> tuple[list[float], list[float]]:
    """Inverse of :func:`pose_matrix`."""
    with warnings.catch_warnings():
        # gimbal lock only means yaw is folded into roll: still an exact rpy
        warnings.simplefilter("ignore", UserWarning)
        rpy = Rotation.from_matrix(T[:3, :3]).as_euler("xyz")
    return list(map(float, T[:3, 3])), list(map(float, rpy))


def error_matrix(error: Any) -> np.ndarray:
    """A calibration error ``[dx, dy, dz, droll, dpitch, dyaw]`` as a transform."""
    e = np.zeros(6) if error is None else np.asarray(error, dtype=float)
    if e.shape != (6,):
        raise ValueError(f"a pose error has 6 values [dx, dy, dz, droll, dpitch, dyaw], got {e.tolist()}")
    return pose_matrix(e[:3], e[3:])


@dataclass(frozen=True)
class CellErrors:
    """Differences between the true cell and its nominal model (sim only).

    ``robot2_base``: true base = nominal base * error (the poorly calibrated
    relative pose). ``workpiece``: true workpiece frame = nominal * error
    (loop d's uncertainty). Each is ``[dx, dy, dz, droll, dpitch, dyaw]``.
    """

    robot2_base: tuple[float, ...] = (0.0,) * 6
    workpiece: tuple[float, ...] = (0.0,) * 6


def _origin(parent_el: ET.Element, T: np.ndarray) -> None:
    xyz, rpy = matrix_to_xyz_rpy(T)
    ET.SubElement(parent_el, "origin", xyz=_numbers(xyz), rpy=_numbers(rpy))


def _numbers(values: list[float]) -> str:
    # 17 significant digits: a zero calibration error stays exactly zero after the round trip
    return " ".join(f"{v:.17g}" for v in values)


def _geometry(link: ET.Element, spec: Mapping[str, Any], name: str,
              tags: tuple[str, ...] = ("visual", "collision")) -> None:
    """Visual + collision (or only ``tags``) for a tool frame from its ``geometry`` entry."""
    for tag in tags:
        el = ET.SubElement(link, tag)
        _origin(el, pose_matrix(spec.get("xyz", [0, 0, 0]), spec.get("rpy", [0, 0, 0])))
        g = ET.SubElement(el, "geometry")
        if "cylinder" in spec:
            c = spec["cylinder"]
            ET.SubElement(g, "cylinder", radius=str(c["radius"]), length=str(c["length"]))
        elif "box" in spec:
            ET.SubElement(g, "box", size=" ".join(str(v) for v in spec["box"]["size"]))
        elif "sphere" in spec:
            ET.SubElement(g, "sphere", radius=str(spec["sphere"]["radius"]))
        else:
            raise ValueError(f"tool {name}: geometry needs cylinder, box or sphere")
        if tag == "visual" and "rgba" in spec:
            m = ET.SubElement(el, "material", name=f"{name}_material")
            ET.SubElement(m, "color", rgba=" ".join(str(v) for v in spec["rgba"]))


def _prefixed_arm(urdf_file: str, prefix: str) -> list[ET.Element]:
    """The links and joints of one arm URDF with every name prefixed."""
    root = ET.parse(URDF_DIR / urdf_file).getroot()
    out = []
    for el in root:
        if el.tag not in ("link", "joint"):
            continue
        el = copy.deepcopy(el)
        el.set("name", prefix + el.get("name"))
        for ref in ("parent", "child"):
            sub = el.find(ref)
            if sub is not None:
                sub.set("link", prefix + sub.get("link"))
        for mat in el.iter("material"):
            mat.set("name", prefix + mat.get("name"))
        out.append(el)
    return out


def build_cell_urdf(cfg: Mapping[str, Any] | None = None, errors: CellErrors | None = None,
                    carried: Mapping[str, Mapping[str, Any]] | None = None) -> str:
    """The whole cell as one URDF string rooted at ``world``.

    ``errors`` (the simulated cell's truth) moves robot 2's base and the
    workpiece frame by the calibration errors; ``None`` gives the nominal model.
    ``carried`` adds collision-only shapes to tool frames, by frame name, each a
    ``geometry`` entry as in ``cell.yaml`` (the plate robot 1 carries, whose
    mesh the simulation builds itself): what a consumer that keeps clear of the
    robots, such as the people tracker's robot mask, must see of them.
    """
    cfg = load_cell_config() if cfg is None else cfg
    errors = errors or CellErrors()
    unknown = set(carried or ()) - set(cfg.get("tools", {})) - set(cfg.get("fixed_frames", {}))
    if unknown:
        raise ValueError(f"carried shapes on frames the cell does not have: {sorted(unknown)}")
    robot = ET.Element("robot", name="itasc_cell")
    ET.SubElement(robot, "link", name="world")
    for key, rc in cfg["robots"].items():
        prefix = rc["prefix"]
        T = pose_matrix(rc["base"]["xyz"], rc["base"]["rpy"])
        if key == "robot2":
            T = T @ error_matrix(errors.robot2_base)
        j = ET.SubElement(robot, "joint", name=f"world-{prefix}base_link", type="fixed")
        ET.SubElement(j, "parent", link="world")
        ET.SubElement(j, "child", link=f"{prefix}base_link")
        _origin(j, T)
        robot.extend(_prefixed_arm(rc["urdf"], prefix))
    frames = dict(cfg.get("tools", {}))
    frames.update(cfg.get("fixed_frames", {}))
    for name, tc in frames.items():
        T = pose_matrix(tc["xyz"], tc["rpy"])
        if name == "workpiece":
            T = T @ error_matrix(errors.workpiece)
        link = ET.SubElement(robot, "link", name=name)
        if "geometry" in tc:
            _geometry(link, tc["geometry"], name)
        if carried and name in carried:
            _geometry(link, carried[name], name, ("collision",))
        j = ET.SubElement(robot, "joint", name=f"{tc['parent']}-{name}", type="fixed")
        ET.SubElement(j, "parent", link=tc["parent"])
        ET.SubElement(j, "child", link=name)
        _origin(j, T)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def arm_joints(urdf_file: str) -> list[str]:
    """The movable (non-fixed) joints of an arm URDF in ``urdf/``, unprefixed, in file order (base to tip)."""
    root = ET.parse(URDF_DIR / urdf_file).getroot()
    return [el.get("name") for el in root.iter("joint") if el.get("type") != "fixed"]


def joint_names(cfg: Mapping[str, Any] | None = None) -> list[str]:
    """The cell's joint names in contract order: the robots in ``cfg`` order, each arm's joints base to tip
    (the paper's cell: robot1_joint_1..6, robot2_joint_1..6)."""
    cfg = load_cell_config() if cfg is None else cfg
    return [rc["prefix"] + j for rc in cfg["robots"].values() for j in arm_joints(rc["urdf"])]


def nominal_posture(cfg: Mapping[str, Any] | None = None) -> np.ndarray:
    """The nominal working posture in :func:`joint_names` order."""
    cfg = load_cell_config() if cfg is None else cfg
    posture = cfg["nominal_posture"]
    missing = [n for n in joint_names(cfg) if n not in posture]
    if missing:
        raise ValueError(f"cell.yaml nominal_posture lacks {missing}")
    return np.array([float(posture[n]) for n in joint_names(cfg)])
