"""The two arms as stiff, velocity-controlled industrial robots.

An industrial arm's joint servo tracks its commanded velocity within a few
milliseconds and is far stiffer than anything in this task touches (the
contact spring is 5000 N/m, the probe weighs 0.45 kg). So the joints are not
simulated through PyBullet's multibody dynamics: :class:`VelocityControlledJoints`
integrates the commanded velocities exactly (piecewise-constant acceleration,
bounded by the acceleration limits, velocity limits from the URDF, braking
before the position limits) at the physics rate, and the scene then *resets*
PyBullet's joint states to the result. That keeps the motion deterministic,
independent of solver stiffness and step size, and exactly what the solver
commanded (within the limits), which is what a real controller cabinet does;
PyBullet supplies the geometry: link poses, ray casts, rendering.

Pure numpy, plus :func:`solve_frame_ik` (Pinocchio), the test hook that poses
a frame of the cell.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits: position [rad], velocity [rad/s], acceleration [rad/s^2]."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.lower)
        for name in ("upper", "velocity", "acceleration"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"joint limits: '{name}' has {len(getattr(self, name))} values, expected {n}")
        if np.any(np.asarray(self.velocity) <= 0) or np.any(np.asarray(self.acceleration) <= 0):
            raise ValueError("joint limits: velocity and acceleration limits must be positive")


class VelocityControlledJoints:
    """Exact integrator of commanded joint velocities with limits and a command watchdog.

    Each physics step of length ``dt``: the target is the last accepted
    command (zero once the command is older than ``command_timeout`` seconds of
    sim time: the watchdog), clipped to the velocity limit and to
    ``sqrt(2 a d)`` towards a position limit ``d`` away (so the joint brakes
    to rest at the limit); the velocity moves towards it by at most
    ``a dt``; the position advances by the trapezoid of the old and new
    velocity, exact for the constant acceleration within the step.
    """

    def __init__(self, limits: JointLimits, q0: np.ndarray, dt: float, command_timeout: float = 0.1):
        self.limits = JointLimits(*(np.asarray(v, dtype=float) for v in (
            limits.lower, limits.upper, limits.velocity, limits.acceleration)))
        self.n = len(self.limits.lower)
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.n,):
            raise ValueError(f"initial posture has {q0.size} values, expected {self.n}")
        self.q = np.clip(q0, self.limits.lower, self.limits.upper)
        self.qdot = np.zeros(self.n)
        self.dt = float(dt)
        self.command_timeout = float(command_timeout)
        self._target = np.zeros(self.n)
        # per joint, so that one robot's command topic going silent stops that robot only
        self._command_time = np.full(self.n, -np.inf)
        self.watchdog_active = np.ones(self.n, dtype=bool)

    def command(self, qdot: np.ndarray, t: float, indices: Sequence[int] | None = None) -> None:
        """Accept a velocity command [rad/s] at sim time ``t`` for all joints or ``indices``.

        Raises ``ValueError`` for a wrong length or non-finite values (the
        caller logs it); nothing is changed then.
        """
        sel = np.arange(self.n) if indices is None else np.asarray(indices, dtype=int)
        qdot = np.asarray(qdot, dtype=float)
        if qdot.shape != sel.shape:
            raise ValueError(f"a joint velocity command needs {sel.size} values, got {qdot.size}")
        if not np.all(np.isfinite(qdot)):
            raise ValueError("a joint velocity command must be finite (NaN or inf received)")
        self._target[sel] = qdot
        self._command_time[sel] = t

    def step(self, t: float) -> None:
        """Advance to sim time ``t`` (one ``dt`` after the previous step)."""
        lim = self.limits
        stale = t - self._command_time > self.command_timeout + 1e-9
        self.watchdog_active = stale
        target = np.where(stale, 0.0, np.clip(self._target, -lim.velocity, lim.velocity))
        # braking distance: never faster towards a limit than the joint can stop in
        room_up = np.maximum(lim.upper - self.q, 0.0)
        room_down = np.maximum(self.q - lim.lower, 0.0)
        target = np.minimum(target, np.sqrt(2.0 * lim.acceleration * room_up))
        target = np.maximum(target, -np.sqrt(2.0 * lim.acceleration * room_down))
        dv = np.clip(target - self.qdot, -lim.acceleration * self.dt, lim.acceleration * self.dt)
        v_new = self.qdot + dv
        q_new = self.q + 0.5 * (self.qdot + v_new) * self.dt
        hit = (q_new > lim.upper) | (q_new < lim.lower)
        self.q = np.clip(q_new, lim.lower, lim.upper)
        self.qdot = np.where(hit, 0.0, v_new)

    def reset(self, q: np.ndarray) -> None:
        """Put the joints at ``q`` at rest (test hook; clipped to the limits)."""
        self.q = np.clip(np.asarray(q, dtype=float), self.limits.lower, self.limits.upper)
        self.qdot = np.zeros(self.n)
        self._target = np.zeros(self.n)
        self._command_time = np.full(self.n, -np.inf)


def solve_frame_ik(
    urdf: str,
    frame: str,
    T_world_target: np.ndarray,
    joint_names: Sequence[str],
    q0: np.ndarray,
    moving: Sequence[str],
    iterations: int = 300,
    tol: float = 1e-10,
) -> np.ndarray:
    """Joint values (in ``joint_names`` order) that put ``frame`` at ``T_world_target``.

    Damped least-squares on the frame's local 6D error (Pinocchio), moving
    only the joints in ``moving`` and staying inside the URDF's joint limits;
    starts from ``q0``. Raises if it does not converge (the target is out of
    reach).
    """
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    fid = model.getFrameId(frame)
    if fid >= model.nframes:
        raise ValueError(f"frame {frame!r} is not in the URDF")
    idx_q = [model.idx_qs[model.getJointId(n)] for n in joint_names]
    idx_v = [model.idx_vs[model.getJointId(n)] for n in moving]
    q = pin.neutral(model)
    q[idx_q] = np.asarray(q0, dtype=float)
    target = pin.SE3(np.asarray(T_world_target, dtype=float))
    err = np.inf
    for _ in range(iterations):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        e = pin.log6(data.oMf[fid].actInv(target)).vector
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)[:, idx_v]
        Jlog = pin.Jlog6(data.oMf[fid].actInv(target))
        J = -Jlog @ J
        dv = np.zeros(model.nv)
        dv[idx_v] = -J.T @ np.linalg.solve(J @ J.T + 1e-10 * np.eye(6), e)
        # projected onto the joint limits: the arm's controller would clip an outside solution
        q = np.clip(pin.integrate(model, q, dv), model.lowerPositionLimit, model.upperPositionLimit)
    if err > 1e-6:
        raise ValueError(f"IK for {frame!r} did not converge (residual {err:.2e}): target out of reach?")
    return np.asarray(q[idx_q], dtype=float)
