"""The paper's task's phases (guarded approach -> contour following -> stop) and camera pointing's priority."""

from __future__ import annotations

import math

from itasc_core.model.task import Task
from itasc_core.tasks.contour_following.model import (
    CAMERA_DEMOTED_LEVEL,
    CAMERA_ROWS,
    ContourFollowingTask,
)

APPROACH, CONTOUR = "approach", "contour"


class ContourPhases:
    """Guarded approach, then contour following (the controller's :class:`PhaseLogic` for this task).

    ``approach``: no motion along the contour (``y2`` velocity 0) and the
    penetration ``y3`` driven at ``approach.speed`` without feedback, since
    before contact the model contour is only a guess; the force and vision
    readings are not used. When the contact force exceeds
    ``approach.contact_force`` the contour model is re-initialised at the
    probe (``y = R + F/K``, ``theta`` from the force direction) and the phase
    becomes ``contour``: ``y2 = speed``, ``y3 = force / K``. A force below half
    the contact threshold for ``approach.lost_contact_time`` means contact is
    lost: back to ``approach`` (force and vision readings unused meanwhile).
    Back to a contour the model has followed, the approach closes the model's
    gap faster (:meth:`approach_rate`).
    """

    def __init__(self, task: ContourFollowingTask):
        self.task = task
        p = task.params
        self.speed = float(p["speed"])
        self.penetration = float(p["force"]) / float(p["stiffness"])
        self.approach_speed = float(p["approach"]["speed"])
        self.contact_force = float(p["approach"]["contact_force"])
        self.K = float(p["stiffness"])
        self.lost_contact_time = float(p["approach"].get("lost_contact_time", 0.2))
        self.return_speed = float(p["approach"].get("return_speed", self.approach_speed))
        self.return_margin = float(p["approach"].get("return_margin", 0.0))
        self.return_gain = float(p["gains"]["y3"])
        #: the task holds the probe (a force limit, a silent F/T sensor): y3's rate is not the phases' to set
        self.held = False
        self.contact_time: float | None = None
        self._low_since: float | None = None

    def configure(self, phase: str) -> None:
        t = self.task
        if phase == APPROACH:
            t.constraint("y2").desired = 0.0
            t.constraint("y3").kind = "vel"
            t.constraint("y3").desired = self.approach_speed
        elif phase == CONTOUR:
            t.constraint("y2").desired = self.speed
            t.constraint("y3").kind = "eq"
            t.constraint("y3").desired = self.penetration
        t.refresh()

    def approach_rate(self, y3: float) -> float:
        """The guarded approach's penetration rate [m/s] at the model's penetration ``y3`` [m] (< 0: a gap).

        The first approach, whose model contour is a guess, and the last ``approach.return_margin`` [m] of a
        gap move at ``approach.speed``. Back to a contour the model has followed (a lost contact), the rest of
        the gap closes at ``approach.speed + K_p (-y3 - margin)`` (``K_p``: y3's gain), at most
        ``approach.return_speed`` [m/s].
        """
        if self.contact_time is None:
            return self.approach_speed
        extra = self.return_gain * max(0.0, -y3 - self.return_margin)
        return max(self.approach_speed, min(self.return_speed, self.approach_speed + extra))

    def step(self, controller, t: float, readings):
        if controller.phase == CONTOUR:
            forces = [r.value for r in readings if r.name == "z1" and math.isfinite(r.value)]
            low = any(f < 0.5 * self.contact_force for f in forces)
            high = any(f >= 0.5 * self.contact_force for f in forces)
            if high:
                self._low_since = None
            elif low and self._low_since is None:
                self._low_since = t
            if self._low_since is not None and t - self._low_since > self.lost_contact_time:
                # contact lost (a corner, a gap): back to the guarded approach from here
                self._low_since = None
                controller.set_phase(APPROACH)
                self.configure(APPROACH)
                return [r for r in readings if r.name not in ("z1", "z2", "z3")]
            # without contact the force says nothing about the contour: not used until it is back
            return [r for r in readings if not (self._low_since is not None and r.name in ("z1", "z2", "z3"))]
        if controller.phase != APPROACH:
            return readings
        if not self.held and self.contact_time is not None:
            self.task.set_desired("y3", self.approach_rate(self.task.output("y3")))
        forces = [r for r in readings if r.name == "z1" and math.isfinite(r.value)]
        if forces and forces[-1].value > self.contact_force:
            f = forces[-1].value
            thetas = [r.value for r in readings if r.name == "z2" and math.isfinite(r.value)]
            task = self.task
            chi_f = task.contour.initialise(task.scene, task.chi_u, y=task.params["radius"] + f / self.K,
                                            theta=thetas[-1] if thetas else 0.0)
            task.reclose("a", chi_f)
            controller.set_phase(CONTOUR)
            self.configure(CONTOUR)
            self.contact_time = t
            # this step's contact readings built the new model: they are not evidence against it
        return [r for r in readings if r.name not in ("z1", "z2", "z3")]


def set_camera_level(task: Task, demoted: bool) -> None:
    """Camera pointing's rows (y8-y10) one level below the contact and the distance, or back among them
    (the decision is :class:`itasc_core.supervision.CameraPriority`'s). The caller resets its solver's
    active set: the levels' shapes change."""
    level = CAMERA_DEMOTED_LEVEL if demoted else 0
    for name in CAMERA_ROWS:
        task.set_level(name, level)


def apply_camera_priority(camera: CameraPriority, task: Task, solver, t: float, solve, may: bool = True
                          ) -> bool | None:
    """One step of ``camera``'s policy on the last solve (``SolveResult``): when it decides, the camera rows
    change level and ``solver``'s active set is reset. Returns the decision (True: demoted) or None."""
    change = camera.update(t, solve.scale, solve.level_scale, may)
    if change is not None:
        set_camera_level(task, change)
        solver.reset()
    return change


class CameraPriority:
    """Camera pointing (loop c) drops one priority level while the primary level cannot be met.

    When the joint box cannot hold all ten primary constraints, the solver scales the whole level
    down (its direction kept), the contact and the minimum distance included: a person beside or
    behind robot 1 that camera 1 cannot reach froze the robots at 80 N. Camera pointing is the one
    primary subtask that neither touches the workpiece nor keeps anyone safe, so from the next step it
    gets what the contact and the distance leave (a level of its own above the posture rows) instead of
    being switched off, and returns to the primary level once it has been met in full there for
    ``hold`` s. While all ten fit, both arrangements give the same motion.
    """

    def __init__(self, hold: float = 1.0) -> None:
        self.hold = float(hold)
        self.demoted = False
        self._met_since: float | None = None

    def demote(self) -> bool:
        """Demote the camera rows now, whatever the last solve (the people tracker back after the fallback:
        camera 1 may point far off the person, and the primary level's first steps would trade the contact
        for it); True if they were not demoted yet. They return by :meth:`update`'s rule."""
        if self.demoted:
            return False
        self.demoted, self._met_since = True, None
        return True

    def update(self, t: float, scale: float, level_scale: list[float], may_demote: bool) -> bool | None:
        """After a step at time ``t`` whose top level was scaled by ``scale`` (each level's fraction in
        ``level_scale``): True to demote the camera rows now, False to promote them back, None to keep
        them where they are. ``may_demote``: a person is tracked and camera pointing weighs anything."""
        if not self.demoted:
            if scale < 1.0 and may_demote:
                self.demoted, self._met_since = True, None
                return True
            return None
        if not (scale >= 1.0 and len(level_scale) > 1 and level_scale[1] >= 1.0):
            self._met_since = None
        elif self._met_since is None:
            self._met_since = t
        elif t - self._met_since >= self.hold:
            self.demoted, self._met_since = False, None
            return False
        return None
