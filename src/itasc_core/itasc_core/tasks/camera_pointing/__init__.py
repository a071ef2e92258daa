"""The second task, in a second cell: a 7-DOF arm keeps its camera on the closest person's head.

* :mod:`.model`: loop ``t`` (camera -> head -> the person on the floor), its outputs, constraints and the
  controller;
* :mod:`.runtime`: its ROS interface for the solver node (the tracker's closest person in).
"""

from itasc_core.tasks.camera_pointing.model import (
    PERSON_CONSTRAINTS,
    UNCERTAINTY,
    CameraPointingTask,
    build,
    load_cell,
    load_config,
    make_controller,
)

__all__ = ["PERSON_CONSTRAINTS", "UNCERTAINTY", "CameraPointingTask", "build", "load_cell", "load_config",
           "make_controller"]
