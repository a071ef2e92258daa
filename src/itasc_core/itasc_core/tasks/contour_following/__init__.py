"""The paper's task: contour following among people, as a package written against the task API.

* :mod:`.model`: the four loops, outputs, constraints and measurements, and loop a's contour model;
* :mod:`.sensors`: the F/T sensor's and camera 2's readings as measurements;
* :mod:`.phases`: guarded approach -> contour following -> stop, and camera pointing's priority;
* :mod:`.safety`: the F/T and people-tracker watchdogs, the minimum distance's bound;
* :mod:`.controller`: the controller (estimator, gates, holds, drift, phases) from the configuration;
* :mod:`.runtime`: its ROS interface for the solver node (inputs, publications, service, parameters).
"""

from itasc_core.tasks.contour_following.controller import make_controller
from itasc_core.tasks.contour_following.model import (
    CAMERA_DEMOTED_LEVEL,
    CAMERA_ROWS,
    PERSON_CONSTRAINTS,
    PLANE,
    PRIMARY,
    SECONDARY_LEVEL,
    UNCERTAINTY,
    ContourFollowingTask,
    ContourModel,
    build,
    load_config,
    plane_uncertainty,
)
from itasc_core.tasks.contour_following.phases import (
    APPROACH,
    CONTOUR,
    CameraPriority,
    ContourPhases,
    apply_camera_priority,
    set_camera_level,
)
from itasc_core.tasks.contour_following.sensors import (
    FrictionAngle,
    camera2_rotation,
    camera_theta,
    contact_force,
    force_measurements,
)

__all__ = [
    "APPROACH", "CAMERA_DEMOTED_LEVEL", "CAMERA_ROWS", "CONTOUR", "PERSON_CONSTRAINTS", "PLANE", "PRIMARY",
    "SECONDARY_LEVEL", "UNCERTAINTY", "CameraPriority", "ContourFollowingTask", "ContourModel", "ContourPhases",
    "FrictionAngle",
    "apply_camera_priority", "build", "camera2_rotation", "camera_theta", "contact_force", "force_measurements",
    "load_config", "make_controller", "plane_uncertainty", "set_camera_level",
]
