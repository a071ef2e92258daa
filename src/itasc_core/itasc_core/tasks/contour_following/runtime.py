"""The paper's task on a ROS graph: its inputs, publications, service, parameters, phases and safety rules.

Written only against :class:`itasc_core.runtime.TaskRuntime`; the solver node knows nothing more of it.
Inputs: the F/T sensor (``z1``, ``z2``, tared once when known unloaded), the laser distance sensor
(``z6``), the people tracker's closest person (an external estimate of ``x_p``, ``y_p``) and camera 2's
contour tangent (``z3`` and the curvature). Per step it keeps the contact (a hold without the F/T sensor
or above the force limit), the minimum distance (loop b's bound from the person estimate plus its
uncertainty, or the fallback's from where the prediction left the person while the tracker is silent) and
camera pointing's priority, and moves through guarded approach -> contour following -> stop.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from itasc_core.controller import ExternalEstimate, Reading, StepResult
from itasc_core.description import cell
from itasc_core.model.robots import RobotScene
from itasc_core.runtime import (
    REFERENCE_EVERY,
    Input,
    Parameter,
    Publication,
    SafetyRule,
    Service,
    StampedPath,
    StampedPoint,
    StepInputs,
    TaskRuntime,
)
from itasc_core.tasks.contour_following.controller import make_controller
from itasc_core.tasks.contour_following.model import CAMERA_ROWS, build, load_config
from itasc_core.tasks.contour_following.phases import (
    APPROACH,
    CONTOUR,
    CameraPriority,
    apply_camera_priority,
    set_camera_level,
)
from itasc_core.tasks.contour_following.safety import Supervisor, SupervisorConfig, distance_bound
from itasc_core.tasks.contour_following.sensors import (
    FrictionAngle,
    bias_file,
    camera2_rotation,
    camera_theta,
    contact_force,
    force_measurements,
    load_bias,
    save_bias,
)

#: the constraints of loops b (the minimum distance) and c (camera pointing)
LOOP_OF = {"y7": "b", "y8": "c", "y9": "c", "y10": "c"}
#: the drives' acceleration limits [rad/s^2] of the paper's cell, robot 1's joints then robot 2's
ACCELERATION_LIMITS = (4.0, 4.0, 4.0, 8.0, 8.0, 10.0, 3.0, 3.0, 3.0, 6.0, 6.0, 8.0)


class ContourFollowingRuntime(TaskRuntime):
    """Contour following among people, as the solver node runs it (see the module docstring)."""

    name = "contour_following"
    description = "contour following among people: force, vision, laser distance, people tracker"
    inputs = (
        Input("ft", "/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped",
              "z1 (contact force: loop a's y) and z2 (its direction: theta) after the bias and the probe's weight",
              overridable=True, order=0),
        Input("range", "/laser_distance/range", "sensor_msgs/msg/Range",
              "z6 (loop d's distance d along the beam); out of range: no reading", overridable=True, order=1),
        Input("person", "/people/closest", "nav_msgs/msg/Odometry",
              "external estimate of the closest person (x_p, y_p) with its velocity and covariance",
              qos="reliable", order=2),
        Input("tangent", "/contour/tangent", "geometry_msgs/msg/Vector3Stamped",
              "z3 (theta, from camera 2's tangent angle) and the contour's curvature (x angle, y curvature, "
              "z confidence)", qos="reliable", order=3),
        Input("people", "/people/poses", "geometry_msgs/msg/PoseArray",
              "the tracker's people of every scan: its heartbeat (an empty one after the last closest person: "
              "nobody in view, loops b and c off, no fallback)", qos="reliable", order=4),
    )
    publications = (
        Publication("/itasc/contact", "std_msgs/msg/Bool", "contact established (the vision starts tracking)",
                    qos="latched"),
        Publication("/people/reference_point", "geometry_msgs/msg/PointStamped",
                    "the workpiece's position: the tracker's closest person is the one closest to it"),
        Publication("/itasc/contour_estimate", "nav_msgs/msg/Path",
                    "the estimated contour in `workpiece`, x along the estimated tangent (1 Hz)"),
    )
    services = (Service("/itasc/tare_ft", "std_srvs/srv/Trigger",
                        "zero the F/T bias from the latest reading (the probe must be free)"),)
    safety = (
        SafetyRule("ft_silent", "no F/T reading for ft_timeout s", "the contour task holds: no motion along the "
                   "contour, no pushing"),
        SafetyRule("force_limit", "contact force above force_limit", "the contour task backs off at retreat_speed"),
        SafetyRule("laser_silent", "no laser distance reading for laser_timeout s (silent, or no echo)",
                   "loop d's plane coordinates held at their last estimate (at 0 before the first reading)"),
        SafetyRule("no_person", "no person estimate yet, or the tracker's latest scan shows nobody",
                   "loops b and c off"),
        SafetyRule("person_lost", "people tracker silent for person_predict s", "camera pointing off; robot 1 "
                   "keeps the distance in force then from where the person was carried to, growing at "
                   "fallback_speed by at most max_inflation, never less than the minimum distance; the tracker "
                   "back: camera pointing below the contact until it fits"),
        SafetyRule("person_margin", "always", "the minimum distance grows by person_sigma_margin standard "
                   "deviations of the estimate (at most 0.2 m), and holds for distance_frame too"),
        SafetyRule("end", "arc length above stop_arc_length", "phase stop: zero velocities"),
    )
    phases = (APPROACH, CONTOUR, "stop")
    start_phase = APPROACH

    def __init__(self, config_path: str | None = None) -> None:
        self.cell_cfg = cell.load_cell_config()
        self.parameters = (
            Parameter("stop_arc_length", 1.5, "m of contour, then a clean stop"),
            Parameter("retreat_speed", 0.005, "m/s: above force_limit the probe backs off at this rate"),
            Parameter("camera_demote_hold", 1.0, "s the primary level must fit before camera pointing returns "
                      "to it"),
            Parameter("ft_timeout", 0.1, "s without an F/T reading: the contour task holds", read_only=True),
            Parameter("force_limit", 120.0, "N of contact force above which the contour task backs off",
                      read_only=True),
            Parameter("person_predict", 1.0, "s the tracker's last person is carried along its velocity",
                      read_only=True),
            Parameter("fallback_speed", SupervisorConfig.fallback_speed, "m/s the distance robot 1 keeps grows at "
                      "once the tracker's prediction has ended (person_lost): the fastest growth, rounded down, at "
                      "which robot 2 kept the contact force within 3 N of its goal in an offline closed loop with "
                      "the drives' acceleration limits (docs/readings.md)", read_only=True),
            Parameter("max_inflation", SupervisorConfig.max_inflation, "m the distance robot 1 keeps while the "
                      "tracker is silent grows by at most: the largest growth after which robot 2 still kept the "
                      "contact force within 3 N of its goal in that closed loop (its reach)", read_only=True),
            Parameter("person_sigma_margin", 2.0, "standard deviations of the person estimate added to the "
                      "minimum distance (at most 0.2 m)"),
            Parameter("distance_frame", "robot1_tool0", "frame whose horizontal distance to the person must stay "
                      ">= the minimum distance too ('' = o1b only)", read_only=True),
            Parameter("probe_mass", float(self.cell_cfg["probe"]["mass"]), "kg below the F/T sensor's measuring "
                      "frame"),
            Parameter("use_vision", True, "false: /contour/tangent is ignored (a cell without camera 2)"),
            Parameter("vision_min_confidence", 0.3, "tangents below this confidence are not used"),
            Parameter("tare_on_start", True, "zero the F/T bias from the first reading if it shows no load",
                      read_only=True),
            Parameter("tare_max_force", 5.0, "N: a first reading further than this from the probe's weight (and "
                      "the kept bias) is a load, not a bias: no tare at start", read_only=True),
            Parameter("ft_bias_file", "", "where the F/T bias is kept across restarts ('' = "
                      "$ROS_HOME/itasc/ft_bias.yaml); a tare writes it", read_only=True),
        )
        super().__init__(config_path)
        self.cfg = load_config(self.config_path)  # checked now: a bad file is named before anything moves
        self.ft_bias = np.zeros(3)
        self.contact = False
        self.t_contact: float | None = None
        self.person_lost = False
        self.fallbacks = 0  # times the tracker's silence outlasted the prediction (person_lost)
        self.recoveries = 0  # times the tracker came back from it
        self.no_person = True  # until the tracker's first estimate: loops b and c off
        self.contour_hold = False
        self._retreat = False
        self._person_id = ""
        self._person_margin = 0.0
        self._person_switched = False
        self._last_force_ft: np.ndarray | None = None
        self._decision = None
        self._handlers = {"ft": self._on_ft, "range": self._on_range, "person": self._on_person,
                          "people": self._on_people,
                          "tangent": self._on_tangent}
        self._steps = 0

    # ------------------------------------------------------------------ model
    def default_cell(self) -> tuple[str, list[str]]:
        return cell.build_cell_urdf(self.cell_cfg), cell.joint_names(self.cell_cfg)

    def acceleration_limits(self) -> list[float]:
        return list(ACCELERATION_LIMITS)

    def build(self, scene: RobotScene, phase: str | None = None) -> None:
        p = self.params
        self.task = build(self.cfg, self.cell_cfg, scene)
        self.controller = ctl = make_controller(self.task, phase=phase or self.start_phase)
        # the runtime supervises the person itself (carried, then the fallback): no gate on z4
        ctl.gates = [gt for gt in ctl.gates if gt.measurement != "z4"]
        # the tracker's person is for its scan's time: carried to the step for as long as a silent tracker's is
        ctl.external_horizon = float(p["person_predict"])
        # only sensors whose coordinates no other reading corrects (the laser: loop d's plane)
        ctl.recover = {"z6"}
        self._min_distance = float(self.task.params["min_distance"])
        self.sup = Supervisor(SupervisorConfig(ft_timeout=float(p["ft_timeout"]), force_limit=float(p["force_limit"]),
                                               person_predict=float(p["person_predict"]),
                                               fallback_speed=float(p["fallback_speed"]),
                                               max_inflation=float(p["max_inflation"])), self._min_distance)
        self._camera = CameraPriority(float(p["camera_demote_hold"]))
        tp = self.task.params
        fe = tp.get("friction_estimate", {"prior_std": 0.0, "drift": 0.0})  # absent: the model's coefficient
        self.friction = FrictionAngle(float(tp.get("friction", 0.0)), float(fe["prior_std"]), float(fe["drift"]),
                                      float(tp["noise"]["theta_force"]) ** 2)
        self._var_camera = float(tp["noise"]["theta_camera"]) ** 2  # z3's variance at confidence 1
        self._distance_frame = str(p["distance_frame"])
        if self._distance_frame:
            try:
                scene.frame_id(self._distance_frame)
            except KeyError:
                raise ValueError(f"distance_frame {self._distance_frame!r} is not a frame of the model") from None
        self._i_person = np.array([self.task.uncertainty.index("x_p"), self.task.uncertainty.index("y_p")])
        self._tare_pending = bool(p["tare_on_start"]) and ctl.phase == APPROACH
        self._bias_file = bias_file(str(p["ft_bias_file"]))
        kept = load_bias(self._bias_file)
        if kept is not None:
            self.ft_bias = kept
            self.host.info(f"F/T bias {np.round(kept, 3).tolist()} N from {self._bias_file}")

    # ------------------------------------------------------------------ parameters and services
    def set_parameter(self, name: str, value: Any) -> str | None:
        super().set_parameter(name, value)
        if name == "camera_demote_hold":
            self._camera.hold = float(value)
        elif name == "desired.y7":  # the minimum distance: the supervision adds its margins to it every step
            self._min_distance = self.sup.min_distance = float(value)
        return None

    def handles_parameter(self, name: str) -> bool:
        return name == "desired.y7"

    def call(self, service: str, request: Any) -> tuple[bool, str]:
        if service != "/itasc/tare_ft":
            return super().call(service, request)
        if self._last_force_ft is None or self.q is None:
            return False, "no F/T reading or joint state yet"
        self._tare()
        return True, f"F/T bias {np.round(self.ft_bias, 3).tolist()} N"

    def _tare(self, at_start: bool = False) -> None:
        """The bias is what remains of the reading after the probe's weight, with no contact; kept in the bias
        file. ``at_start``: only if the reading shows no load (``tare_max_force``, against the kept bias), so
        that a solver started again while the probe is in contact does not take the contact for a bias."""
        self.task.scene.update(self.q)
        R = self.task.scene.pose("ft_sensor")[:3, :3]
        bias = contact_force(self._last_force_ft, R, float(self.params["probe_mass"]))
        load = float(np.linalg.norm(bias - self.ft_bias))
        if at_start and load > float(self.params["tare_max_force"]):
            self.host.warn("ft_loaded", f"F/T sensor loaded at start ({load:.1f} N beyond the probe's weight and "
                           f"the bias {np.round(self.ft_bias, 3).tolist()} N): not tared (in contact?); "
                           "call /itasc/tare_ft with the probe free")
            return
        self.ft_bias = bias
        try:
            save_bias(self._bias_file, bias)
        except OSError as e:
            self.host.warn("ft_bias_file", f"F/T bias not kept in {self._bias_file}: {e}")
        self.host.info(f"F/T tared: bias {np.round(self.ft_bias, 3).tolist()} N")

    # ------------------------------------------------------------------ inputs
    def on_inputs(self, batch: list[tuple[str, float, Any]], step: StepInputs) -> None:
        # tare from the latest reading before the first step (replayable: not the order DDS delivered them)
        self._tare_at = max((s for k, s, _ in batch if k == "ft"), default=None) if self._tare_pending else None
        super().on_inputs(batch, step)

    def on_input(self, key: str, stamp: float, msg: Any, step: StepInputs) -> None:
        self._handlers[key](stamp, msg, step)

    def _on_ft(self, stamp: float, msg: Any, step: StepInputs) -> None:
        w = msg.wrench.force
        f = np.array([w.x, w.y, w.z])
        if not np.isfinite(f).all():
            self.host.warn("ft_bad", f"/ft_sensor/wrench: non-finite force {f.tolist()} ignored")
            return
        self._last_force_ft = f
        if self._tare_pending and stamp == self._tare_at:
            self._tare_pending = False
            self._tare(at_start=True)
        task, p = self.task, self.params
        contact = contact_force(f, task.scene.pose("ft_sensor")[:3, :3], float(p["probe_mass"]), self.ft_bias)
        z1, z2 = force_measurements(contact)  # z2 as measured: before_step removes the friction turn
        self.sup.ft(stamp, float(np.linalg.norm(contact)))
        step.readings.append(Reading("z1", z1, stamp=stamp))
        if z1 > float(task.params["approach"]["contact_force"]):
            step.readings.append(Reading("z2", z2, stamp=stamp))  # the direction means nothing without contact

    def _on_range(self, stamp: float, msg: Any, step: StepInputs) -> None:
        r = float(msg.range)
        if r == math.inf:
            return  # no echo (REP 117): loop d's coordinates are held by the controller after its timeout
        if not (msg.min_range <= r <= msg.max_range):
            self.host.warn("range_bad", f"/laser_distance/range: range {r} outside [{msg.min_range}, "
                           f"{msg.max_range}] m: ignored")
            return
        step.readings.append(Reading("z6", r, stamp=stamp))

    def _on_person(self, stamp: float, msg: Any, step: StepInputs) -> None:
        pos = np.array([msg.pose.pose.position.x, msg.pose.pose.position.y])
        vel = np.array([msg.twist.twist.linear.x, msg.twist.twist.linear.y])
        cp = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)[:2, :2]
        cv = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)[:2, :2]
        if not (np.isfinite(pos).all() and np.isfinite(vel).all() and np.isfinite(cp).all()
                and np.isfinite(cv).all()):
            self.host.warn("person_bad", "/people/closest: non-finite position, velocity or covariance ignored")
            return
        if msg.header.frame_id not in ("world", ""):
            self.host.warn("person_frame", f"/people/closest in frame {msg.header.frame_id!r}, expected 'world': "
                           "ignored")
            return
        last = self.sup.last_person_position
        if msg.child_frame_id != self._person_id or (last is not None and np.linalg.norm(pos - last) > 0.5):
            self._person_switched = bool(self._person_id)  # another person is now the closest one
            self._person_id = msg.child_frame_id
        step.externals.append(ExternalEstimate(["x_p", "y_p"], pos, vel, cp, cv, stamp))
        self.sup.person(stamp, pos, vel)
        sigma = math.sqrt(max(float(np.max(np.linalg.eigvalsh(0.5 * (cp + cp.T)))), 0.0))
        self._person_margin = min(float(self.params["person_sigma_margin"]) * sigma, 0.2)

    def _on_people(self, stamp: float, msg: Any, step: StepInputs) -> None:
        self.sup.people(stamp, len(msg.poses))

    def _on_tangent(self, stamp: float, msg: Any, step: StepInputs) -> None:
        angle, kappa, conf = msg.vector.x, msg.vector.y, msg.vector.z
        p = self.params
        if not p["use_vision"]:
            return
        if not (math.isfinite(angle) and math.isfinite(kappa) and math.isfinite(conf)):
            self.host.warn("tangent_bad", f"/contour/tangent: non-finite angle {angle}, curvature {kappa} or "
                           f"confidence {conf}: ignored")
            return
        if conf < float(p["vision_min_confidence"]) or self.controller.phase != CONTOUR:
            return
        task = self.task
        step.readings.append(Reading("z3", camera_theta(angle, camera2_rotation(task.scene)),
                                     self._var_camera / max(conf, 0.1) ** 2, stamp))
        task.contour.set_curvature(kappa)

    # ------------------------------------------------------------------ the step
    def supervise(self, now: float) -> list[tuple[str, str]]:
        self._decision = self.sup.decide(now)
        faults = self._decision.faults
        if "z6" in self.controller.held:  # the controller's hold of loop d (as of the last step)
            faults = [*faults, ("laser_silent", f"no laser distance reading for {self.task.params['laser_timeout']} "
                                "s: loop d's plane held at its last estimate")]
        return faults

    def before_step(self, t: float, step: StepInputs) -> None:
        d = self._decision
        task, ctl = self.task, self.controller
        self._remove_friction_turn(t, step)
        if ctl.drive_limits is not None:
            # while the probe is on the contour, a box that cannot hold the primaries keeps the contact first
            ctl.drive_limits.keep_equalities = ctl.phase == CONTOUR
        hold = (d.contour_hold, d.retreat)
        if hold != (self.contour_hold, self._retreat):
            self.contour_hold, self._retreat = hold
            ctl.phases.held = self.contour_hold
            if self.contour_hold:
                task.constraint("y2").desired = 0.0
                task.constraint("y3").kind = "vel"
                # back off (less penetration) above the force limit; only stop without F/T
                task.constraint("y3").desired = -float(self.params["retreat_speed"]) if self._retreat else 0.0
                task.refresh()
            else:
                ctl.phases.configure(ctl.phase if ctl.phase in (APPROACH, CONTOUR) else CONTOUR)
        if d.person_lost != self.person_lost or d.no_person != self.no_person:
            was_lost = self.person_lost
            self.person_lost, self.no_person = d.person_lost, d.no_person
            self.host.reweigh()
            if self.person_lost:
                self.fallbacks += 1
            elif was_lost:
                self.recoveries += 1
                if self._camera.demote():  # from wherever the fallback left camera 1: below the contact
                    set_camera_level(task, True)
                    ctl.solver.reset()
                self.host.info("people tracker back: loops b and c as configured, camera pointing below the "
                               "contact until it fits")
            elif not self.no_person and not self.person_lost:
                self.host.info("person estimate: loops b and c as configured")
            elif self.no_person:
                self.host.info("nobody in view: loops b and c off")
        # the fallback: its distance, from where the prediction left the person; else the estimate's
        lost_at = d.person_position if self.person_lost else None
        base = d.min_distance if lost_at is not None and d.min_distance is not None else self._min_distance
        task.set_desired("y7", self._y7_bound(base + self._person_margin, lost_at))
        if self._person_switched and step.externals:
            self._person_switched = False
            self._reclose_person(step.externals[-1])
        if lost_at is not None:
            # loop b holds its distance from where the prediction left the person (no further drift)
            step.externals[:] = [ExternalEstimate(["x_p", "y_p"], lost_at, np.zeros(2))]

    def weight_scale(self, constraint: str) -> float:
        loop = LOOP_OF.get(constraint)
        if loop is not None and (self.no_person or (loop == "c" and self.person_lost)):
            return 0.0
        return 1.0

    def after_step(self, t: float, result: StepResult) -> None:
        self._steps += 1
        ctl, task = self.controller, self.task
        if result.solve is not None:
            may = not (self.person_lost or self.no_person) and any(task.constraint(n).weight > 0.0
                                                                   for n in CAMERA_ROWS)
            if apply_camera_priority(self._camera, task, ctl.solver, t, result.solve, may):
                self.host.warn("camera_demoted", f"primary level scaled to {result.solve.scale:.2f}: camera "
                               "pointing below the contact and the minimum distance until it fits again")
        if not self.contact and result.phase == CONTOUR:
            self.contact = True
            if self.t_contact is None:
                self.t_contact = t
            self._publish_contact(True)
            self.host.info("contact established: contour following")
        elif self.contact and result.phase == APPROACH:
            self.contact = False  # contact lost: back to the guarded approach; vision re-initialises at the next
            self._publish_contact(False)
            self.host.warn("contact_lost", "contact lost: guarded approach again")
        if result.phase == CONTOUR and task.contour.s_total >= float(self.params["stop_arc_length"]):
            ctl.set_phase("stop")
            self.host.info(f"end of the contour ({task.contour.s_total:.3f} m): stopping")
        if self._steps % REFERENCE_EVERY == 1:
            # the tracker's closest person is the one closest to the workpiece
            xyz = self.task.scene.pose("workpiece")[:3, 3]
            self.host.publish("/people/reference_point", StampedPoint(t, tuple(float(v) for v in xyz)))

    def published_outputs(self, t: float, result: StepResult) -> tuple[np.ndarray, np.ndarray]:
        y, yd = super().published_outputs(t, result)
        # y2 = s lives at velocity level: publish the arc length done and the desired one (Fig. 8)
        i2 = self.task.output_index["y2"]
        y[i2] = self.task.contour.s_total
        yd[i2] = 0.0 if self.t_contact is None else float(self.task.params["speed"]) * (t - self.t_contact)
        return y, yd

    def periodic(self, t: float) -> dict[str, Any]:
        # heading along the estimated tangent: a viewer draws the path's heading, the report its curvature
        self.host.publish("/itasc/contour_estimate", StampedPath(
            t, "workpiece", tuple(self.task.contour.published_path())))
        return {"arc_length_m": self.task.contour.s_total, "camera_demoted": self._camera.demoted,
                "contact": self.contact, "person_fallback": self.person_lost,
                "person_fallbacks": self.fallbacks, "person_recoveries": self.recoveries,
                "friction_estimate": round(self.friction.mu, 4), "friction_updates": self.friction.updates,
                "friction_refused": self.friction.refused}

    def start(self) -> None:
        self._publish_contact(False)

    # ------------------------------------------------------------------ helpers
    def _remove_friction_turn(self, t: float, step: StepInputs) -> None:
        """Each ``z2`` less the estimated friction angle, then camera 2's ``z3`` readings update that angle
        (:class:`FrictionAngle`)."""
        # sliding along +s while following (y2 = speed > 0); held or approaching: no known direction
        sliding = (float(np.sign(self.task.constraint("y2").desired))
                   if self.controller.phase == CONTOUR and not self.contour_hold else 0.0)
        readings = step.readings
        for k, r in enumerate(readings):
            if r.name == "z2":
                stamp = t if r.stamp is None else r.stamp
                readings[k] = Reading("z2", self.friction.correct(stamp, r.value, sliding), r.variance, r.stamp)
        for r in readings:  # after every z2 of the step is kept: a z3 pairs with the nearest
            if r.name == "z3":
                self.friction.observe(t if r.stamp is None else r.stamp, r.value,
                                      self._var_camera if r.variance is None else r.variance)

    def _publish_contact(self, contact: bool) -> None:
        """``/itasc/contact`` (latched): whether the contact is made (the vision tracks while it is)."""
        self.host.publish("/itasc/contact", bool(contact))

    def _reclose_person(self, ext: ExternalEstimate) -> None:
        """Another person became the closest: loops b and c jump, so close them anew from their guesses."""
        task, ctl = self.task, self.controller
        ctl.ekf.set_external(list(ext.coordinates), ext.value, ext.velocity, ext.cov_pos, ext.cov_vel)
        task.scene.update(self.q)
        for name in ("b", "c"):
            try:
                task.reclose(name, task.loop_model(name).loop.initial_guess(task.scene, ctl.ekf.chi_u))
            except RuntimeError as e:
                self.host.warn("reclose", f"loop {name} did not close for the new closest person: {e}")
        ctl.solver.reset()

    def _y7_bound(self, distance: float, person: np.ndarray | None = None) -> float:
        """The bound on ``y7`` that keeps o1b and ``distance_frame`` ``distance`` [m] from ``person`` (horizontal
        position [m] in the world; None: the estimated person)
        (:func:`~itasc_core.tasks.contour_following.safety.distance_bound`)."""
        scene = self.task.scene
        if person is None:
            person = self.controller.ekf.x[self._i_person]
        frame = scene.pose(self._distance_frame)[:2, 3] if self._distance_frame else None
        return distance_bound(distance, scene.pose("workpiece")[:2, 3], frame, person)


def runtime(config_path: str | None = None) -> ContourFollowingRuntime:
    """The registered entry of the paper's task (:mod:`itasc_core.tasks`)."""
    return ContourFollowingRuntime(config_path)
