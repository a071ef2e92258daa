"""A minimal transform tree for evaluating recorded runs.

tf2_ros has no wheel on the package registry; evaluation needs only
"the latest pose of frame A in frame B" while replaying ``/tf`` and
``/tf_static`` in order, which this does by composing parent links.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation


def transform_matrix(t: Any) -> np.ndarray:
    """4x4 matrix of a geometry_msgs/Transform (decoded message or rclpy object)."""
    T = np.eye(4)
    q = t.rotation
    T[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    T[:3, 3] = (t.translation.x, t.translation.y, t.translation.z)
    return T


class TfTree:
    """Latest parent -> child transforms; :meth:`pose` composes them to a common root."""

    def __init__(self) -> None:
        self._parent: dict[str, tuple[str, np.ndarray]] = {}

    def add_message(self, tf_message: Any) -> None:
        for ts in tf_message.transforms:
            self._parent[ts.child_frame_id] = (ts.header.frame_id, transform_matrix(ts.transform))

    def knows(self, frame: str) -> bool:
        return frame in self._parent

    def _to_root(self, frame: str) -> tuple[str, np.ndarray]:
        T = np.eye(4)
        seen = set()
        while frame in self._parent:
            if frame in seen:
                raise ValueError(f"/tf has a loop through {frame}")
            seen.add(frame)
            parent, T_pc = self._parent[frame]
            T = T_pc @ T
            frame = parent
        return frame, T

    def pose(self, target: str, source: str = "world") -> np.ndarray:
        """Pose of ``target`` expressed in ``source`` (4x4)."""
        root_t, T_rt = self._to_root(target)
        root_s, T_rs = self._to_root(source)
        if root_t != root_s:
            raise KeyError(f"no transform chain between {source} and {target}")
        return np.linalg.solve(T_rs, T_rt)
