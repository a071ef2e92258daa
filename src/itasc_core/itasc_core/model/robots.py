"""Several URDF robots in one scene, through Pinocchio (docs/method.md).

The scene is one Pinocchio model built from one URDF rooted at ``world``: the
cell URDF of :mod:`itasc_core.description.cell` (both arms with their base
poses from ``config/cell.yaml``, tool and fixed frames), or any other URDF
composed the same way (see :meth:`RobotScene.from_config`).

Conventions (used by every module of :mod:`itasc_core.model`):

* Poses are 4x4 homogeneous matrices ``T_world_frame``.
* Jacobians and twists are **spatial**: expressed in the world frame with the
  world origin as reference point, stacked ``(v, omega)``. That is Pinocchio's
  ``ReferenceFrame.WORLD``. A rigid body has one spatial twist whichever of its
  points one looks at, which is what lets the loop closure add the twists of
  all the pieces of a kinematic loop without moving reference points.
* Joint vectors use the order given at construction (the contract order of
  docs/design.md for the cell), not Pinocchio's internal order.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from itasc_core.description import cell


class RobotScene:
    """Forward kinematics and world Jacobians of all robots in one scene.

    Call :meth:`update` once per control step with the joint positions; then
    :meth:`pose` and :meth:`jacobian` read the cached results (one
    ``computeJointJacobians`` + ``updateFramePlacements`` per step, done at the
    first of them: a task's loops take their kinematics from their own model,
    :class:`~itasc_core.model.loop.PinocchioLoops`, so most steps need none here).
    """

    def __init__(self, urdf: str, joint_names: Sequence[str] | None = None):
        self.model = pin.buildModelFromXML(urdf)
        self.data = self.model.createData()
        actuated = [n for n in self.model.names[1:] if self.model.joints[self.model.getJointId(n)].nv == 1]
        if len(actuated) != self.model.nv:
            raise ValueError("only 1-DOF joints (revolute, prismatic) are supported in a scene")
        self.joint_names = list(joint_names) if joint_names is not None else actuated
        missing = [n for n in self.joint_names if not self.model.existJointName(n)]
        if missing or len(self.joint_names) != self.model.nv:
            raise ValueError(
                f"joint_names must name all {self.model.nv} joints of the URDF; unknown: {missing}, "
                f"URDF joints: {actuated}"
            )
        # column of each contract-order joint in Pinocchio's velocity vector
        self._v_idx = np.array([self.model.joints[self.model.getJointId(n)].idx_v for n in self.joint_names])
        self._q_idx = np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in self.joint_names])
        self._q_pin = pin.neutral(self.model)
        self.n = len(self.joint_names)
        self.lower = self.model.lowerPositionLimit[self._q_idx].copy()
        self.upper = self.model.upperPositionLimit[self._q_idx].copy()
        self.velocity_limit = self.model.velocityLimit[self._v_idx].copy()
        self._frame_ids: dict[str, int] = {}
        self._jac_cache: dict[int, np.ndarray] = {}
        self.q = np.zeros(self.n)
        self._stale = True

    @classmethod
    def from_cell(cls, cfg: Mapping[str, Any] | None = None) -> RobotScene:
        """The nominal model of the robot cell (``config/cell.yaml``), joints in contract order."""
        cfg = cell.load_cell_config() if cfg is None else cfg
        return cls(cell.build_cell_urdf(cfg), cell.joint_names(cfg))

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> RobotScene:
        """Any scene described like ``cell.yaml`` (robots with URDF, prefix and base pose; tools).

        Joint order: Pinocchio's (robots in ``cfg`` order, joints from base to tip).
        """
        return cls(cell.build_cell_urdf(cfg))

    def frame_id(self, name: str) -> int:
        fid = self._frame_ids.get(name)
        if fid is None:
            if not self.model.existFrame(name):
                raise KeyError(f"frame {name!r} is not in the scene's URDF")
            fid = self.model.getFrameId(name)
            self._frame_ids[name] = fid
        return fid

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics and joint Jacobians for joint positions ``q`` (scene order)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ValueError(f"q needs {self.n} values, got shape {q.shape}")
        self.q = q.copy()
        self._stale = True

    def _kinematics(self) -> None:
        self._q_pin[self._q_idx] = self.q
        pin.computeJointJacobians(self.model, self.data, self._q_pin)
        pin.updateFramePlacements(self.model, self.data)
        self._jac_cache.clear()
        self._stale = False

    def pose(self, frame: str | int) -> np.ndarray:
        """``T_world_frame`` (4x4) at the last :meth:`update`."""
        if self._stale:
            self._kinematics()
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        return self.data.oMf[fid].homogeneous

    def jacobian(self, frame: str | int) -> np.ndarray:
        """Spatial Jacobian (6 x n, world frame, world origin) of the body carrying ``frame``."""
        if self._stale:
            self._kinematics()
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        J = self._jac_cache.get(fid)
        if J is None:
            Jp = pin.getFrameJacobian(self.model, self.data, fid, pin.ReferenceFrame.WORLD)
            J = Jp[:, self._v_idx]
            self._jac_cache[fid] = J
        return J
