"""Kinematic loops ``o1 -> f1 -> f2 -> o2`` and their loop closure (docs/method.md).

A :class:`Loop` is written as two paths that must end at the same pose:

* ``path``: from the scene frame that carries ``o1`` (plus a fixed offset)
  through the uncertainty coordinates of ``o1`` (object pose, paper eq. (2)
  ``chi_uI``), the feature chain ``chi_fI`` to ``f1``, the feature uncertainty
  ``chi_uII``, ``chi_fII`` to ``f2``, ``chi_fIII`` to ``o2``;
* ``o2_path``: from the scene frame that carries ``o2`` (plus a fixed offset)
  through the uncertainty of ``o2``'s own pose (e.g. a person's position in
  the world: ``o2`` attached to the world).

Closure: ``T_w_path(q, chi_f, chi_u) = T_w_o2path(q, chi_u)``. With spatial
twists (world frame, world origin; :mod:`itasc_core.model.robots`) the
derivative of the closure is

    J_q qdot + J_f chidot_f + J_u chidot_u = 0,
    J_q = J_o1(q) - J_o2(q)   (the robots' Jacobians of the bodies carrying o1, o2),
    J_f = columns of the feature motions of ``path``,
    J_u = columns of the uncertainty motions of ``path`` minus those of ``o2_path``,

all analytic (Pinocchio for ``J_q``, :mod:`itasc_core.model.chains` for the
rest; inside a task, :class:`PinocchioLoops` evaluates every loop at once with
the chains as virtual Pinocchio joints, the same model, faster). The
loop-closure solve (:meth:`LoopModel.close`) is Newton on ``chi_f``:
``J_f dchi_f = -log6(T_path T_o2path^-1)``; it initialises ``chi_f`` and
corrects its drift every control step. From it, ``dchi_f/dq = -J_f^-1 J_q``
and ``dchi_f/dchi_u = -J_f^-1 J_u``, from which :mod:`itasc_core.model.task`
derives ``A`` and ``B`` and :mod:`itasc_core.estimation.measurements` the
measurement Jacobians.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from itasc_core.model.chains import Arc, CompiledChain, Fixed, Item, Motion, arc_planar
from itasc_core.model.robots import RobotScene


@dataclass
class Attachment:
    """Where a loop's object frame is carried: a scene frame (``None`` = the world) and a fixed offset."""

    frame: str | None = None
    offset: np.ndarray = field(default_factory=lambda: np.eye(4))


@dataclass
class Loop:
    """A kinematic loop of the task model (paper section IV).

    ``feature_groups`` names the feature coordinates of the sub-motions
    ``(chi_fI, chi_fII, chi_fIII)``: six in total. Any other coordinate that
    occurs in ``path`` or ``o2_path`` must be one of the task's uncertainty
    coordinates. ``initial_guess(scene, chi_u)`` (optional) gives a starting
    ``chi_f`` for the Newton solve, e.g. in closed form from the frame poses.
    """

    name: str
    o1: Attachment
    o2: Attachment
    feature_groups: tuple[Sequence[str], Sequence[str], Sequence[str]]
    path: list[Item]
    o2_path: list[Item] = field(default_factory=list)
    initial_guess: Callable[[RobotScene, np.ndarray], np.ndarray] | None = None
    description: str = ""
    #: after a jump of the inputs (another person becomes the closest), restart the closure from
    #: ``initial_guess``; False when the guess re-initialises a model (loop a's contour)
    reinitialise_on_jump: bool = True

    @property
    def feature_coordinates(self) -> list[str]:
        return [c for g in self.feature_groups for c in g]

    def coordinates_used(self) -> set[str]:
        return {it.coordinate for it in (*self.path, *self.o2_path) if isinstance(it, Motion | Arc)}


class LoopModel:
    """A :class:`Loop` bound to a scene and to the task's uncertainty coordinates; evaluates the closure."""

    def __init__(self, loop: Loop, scene: RobotScene, uncertainty: Sequence[str]):
        self.loop = loop
        self.scene = scene
        self.names = loop.feature_coordinates
        if len(self.names) != 6 or len(set(self.names)) != 6:
            raise ValueError(f"loop {loop.name}: needs six distinct feature coordinates, got {self.names}")
        index: dict[str, tuple[int, int]] = {c: (0, i) for i, c in enumerate(self.names)}
        for j, u in enumerate(uncertainty):
            if u in index:
                raise ValueError(f"loop {loop.name}: {u!r} is both a feature and an uncertainty coordinate")
            index[u] = (1, j)
        if any(index[c][0] == 0 for it in loop.o2_path if isinstance(it, Motion | Arc) for c in [it.coordinate]
               if c in index):
            raise ValueError(f"loop {loop.name}: o2_path may only hold uncertainty coordinates")
        # fixed offsets of o1, o2 go into the compiled chains (cheaper than a 4x4 product per step)
        self._path = CompiledChain([Fixed(loop.o1.offset), *loop.path], index)
        self._o2_path = CompiledChain([Fixed(loop.o2.offset), *loop.o2_path], index)
        self._f_direct = self._path._idx[0].tolist() == list(range(6))
        #: feature coordinates that are angles (driven by rotations): 2 pi ambiguous
        rot = {it.coordinate for it in (*loop.path, *loop.o2_path) if isinstance(it, Motion) and it.kind == "R"}
        self.angular = np.array([c in rot for c in self.names])
        #: set by a task: a :class:`PinocchioLoops` evaluating all its loops, and the task's stacked chi_f
        self.engine: PinocchioLoops | None = None
        self.engine_chi_f: np.ndarray | None = None
        self.uncertainty_indices = sorted({index[c][1] for c in loop.coordinates_used() if index[c][0] == 1})
        self.nu = len(uncertainty)
        self._fid1 = None if loop.o1.frame is None else scene.frame_id(loop.o1.frame)
        self._fid2 = None if loop.o2.frame is None else scene.frame_id(loop.o2.frame)
        self.chi_f = np.zeros(6)
        self.J_f = np.zeros((6, 6))
        self.J_u = np.zeros((6, self.nu))
        self.J_q = np.zeros((6, scene.n))
        self.T_path = np.eye(4)
        self.T_o2 = np.eye(4)
        self.closure_error = np.zeros(6)
        #: dchi_f/dq = -J_f^-1 J_q and dchi_f/dchi_u = -J_f^-1 J_u at the last evaluation
        self.dchi_f_dq = np.zeros((6, scene.n))
        self.dchi_f_du = np.zeros((6, self.nu))
        self._zero_u = np.zeros((6, self.nu))

    def _attach(self, fid: int | None) -> tuple[np.ndarray, np.ndarray | None]:
        if fid is None:
            return _EYE4, None
        return self.scene.pose(fid), self.scene.jacobian(fid)

    def evaluate(self, chi_u: np.ndarray, chi_f: np.ndarray | None = None) -> np.ndarray:
        """Poses, ``J_f``, ``J_u``, ``J_q`` and the closure error at the scene's current ``q``.

        Returns the closure error ``log6(T_path T_o2path^-1)`` (spatial, 6,).
        """
        if chi_f is not None:
            self.chi_f[:] = chi_f
        if self.engine is not None:  # all loops of the task at once (their chi_f are views of one array)
            self.engine.evaluate(self.engine_chi_f, chi_u)
            self.T_path, self.T_o2 = self.engine.poses(self.engine.models.index(self))
            return self.closure_error
        T1, J1 = self._attach(self._fid1)
        T2, J2 = self._attach(self._fid2)
        vf, vu = self.chi_f.tolist(), chi_u.tolist()
        pa, po = self._path, self._o2_path
        p1, f1, u1 = pa._fn(T1.tolist(), vf, vu, pa._fixed, pa._arcs, 1.0)
        p2, f2, u2 = po._fn(T2.tolist(), vf, vu, po._fixed, po._arcs, -1.0)
        # the path holds all six feature motions (o2_path none, checked at construction)
        if self._f_direct:
            self.J_f[:] = np.array(f1).T
        else:
            self.J_f.fill(0.0)
            self.J_f[:, pa._idx[0]] += np.array(f1).T
        self.J_u.fill(0.0)
        if u1:
            self.J_u[:, pa._idx[1]] = np.array(u1).T
        if u2:
            self.J_u[:, po._idx[1]] += np.array(u2).T
        self.T_path = np.array(p1)
        self.T_o2 = np.array(p2)
        if J1 is None and J2 is None:
            self.J_q.fill(0.0)
        elif J2 is None:
            self.J_q[:] = J1
        elif J1 is None:
            np.negative(J2, out=self.J_q)
        else:
            np.subtract(J1, J2, out=self.J_q)
        self.closure_error[:] = pin.log6(pin.SE3(self.T_path) * pin.SE3(self.T_o2).inverse()).vector
        return self.closure_error

    def bind(self, J_f: np.ndarray, J_q: np.ndarray, J_u: np.ndarray, closure_error: np.ndarray,
             chi_f: np.ndarray, dchi_f_dq: np.ndarray, dchi_f_du: np.ndarray) -> None:
        """Work in the given arrays (views into a task's stacked buffers: all loops' derivatives then
        come from one batched solve, and nothing is copied between the loops and the task)."""
        for name, arr in (("J_f", J_f), ("J_q", J_q), ("J_u", J_u), ("closure_error", closure_error),
                          ("chi_f", chi_f), ("dchi_f_dq", dchi_f_dq), ("dchi_f_du", dchi_f_du)):
            arr[...] = getattr(self, name)
            setattr(self, name, arr)

    def derivatives(self) -> None:
        """``dchi_f/dq`` and ``dchi_f/dchi_u`` from the last evaluation (one 6x6 factorisation)."""
        rhs = np.hstack((self.J_q, self.J_u))
        sol = np.linalg.solve(self.J_f, rhs)
        n = self.scene.n
        np.negative(sol[:, :n], out=self.dchi_f_dq)
        np.negative(sol[:, n:], out=self.dchi_f_du)

    def close(self, chi_u: np.ndarray, chi_f0: np.ndarray | None = None, tol: float = 1e-12,
              max_iter: int = 30) -> np.ndarray:
        """Full loop-closure solve (initialisation): Newton on ``chi_f`` until the closure error < ``tol``.

        Raises ``RuntimeError`` when it does not converge (a singular chain or
        an unreachable loop): the caller must say what to fix.
        """
        if chi_f0 is not None:
            self.chi_f[:] = chi_f0
        elif self.loop.initial_guess is not None:
            self.chi_f[:] = self.loop.initial_guess(self.scene, chi_u)
        for _ in range(max_iter):
            e = self.evaluate(chi_u)
            if np.linalg.norm(e) < tol:
                self.derivatives()
                return self.chi_f.copy()
            step = np.linalg.lstsq(self.J_f, -e, rcond=None)[0]
            # limit the step so that a poor initial guess does not jump across Euler branches
            nrm = np.linalg.norm(step)
            if nrm > 0.5:
                step *= 0.5 / nrm
            self.chi_f += step
        e = self.evaluate(chi_u)
        if np.linalg.norm(e) < max(tol, 1e-9):
            self.derivatives()
            return self.chi_f.copy()
        raise RuntimeError(
            f"loop {self.loop.name}: the loop closure did not converge (error {np.linalg.norm(e):.3g}); "
            "check the initial guess, the frames and that the chain is not singular here"
        )


_EYE4 = np.eye(4)


__all__ = ["Attachment", "Fixed", "Loop", "LoopModel", "PinocchioLoops"]


class PinocchioLoops:
    """All loops of a task evaluated at once by Pinocchio: the virtual kinematic chains become joints.

    The robots' model is extended with one branch of 1-DOF joints (prismatic or
    revolute about x, y, z) per elementary motion of every loop path, attached
    to the body that carries the loop's ``o1`` (or ``o2`` for ``o2_path``), the
    fixed offsets becoming joint placements; an :class:`~itasc_core.model.chains.Arc`
    becomes a planar joint moved along the exact arc, its column being the
    planar joint's ``(1, 0, kappa)`` combination. One
    ``computeJointJacobians`` then gives every loop's poses, and its spatial
    (WORLD) Jacobian over ``(q, motions)`` maps by one constant matrix per path
    (signs, shared coordinates) onto ``[J_q | J_f | J_u]``. This is the same
    model as :class:`~itasc_core.model.chains.CompiledChain` (tests compare
    them), about ten times faster than evaluating the chains in Python.
    """

    def __init__(self, scene: RobotScene, models: Sequence[LoopModel], uncertainty: Sequence[str]):
        from itasc_core.model.chains import _cancel_inverse_pairs, _merge_fixed

        self.scene = scene
        self.models = list(models)
        base = scene.model
        self.model = pin.Model(base)
        n, nu = scene.n, len(uncertainty)
        self.n, self.nu = n, nu
        ncol = n + 6 + nu
        self._motions: list[tuple] = []  # (idx_q, sign, blk, col, loop model)
        self._arcs: list[tuple] = []  # (idx_q, arc, mapping matrix, idx_v, column, source index)
        self._dynamic: list[tuple[str, int, pin.SE3 | None, Fixed, pin.SE3 | None]] = []
        self._ends: list[tuple[int, int]] = []
        self._maps: list[tuple[np.ndarray, np.ndarray]] = []
        pending_arcs = []
        for lm in self.models:
            index: dict[str, tuple[int, int]] = {c: (0, i) for i, c in enumerate(lm.names)}
            index.update({u: (1, j) for j, u in enumerate(uncertainty)})
            ends, maps = [], []
            for att, items, fid in ((lm.loop.o1, lm.loop.path, lm._fid1), (lm.loop.o2, lm.loop.o2_path, lm._fid2)):
                if fid is None:
                    parent, acc = 0, pin.SE3(att.offset)
                else:
                    fr = base.frames[fid]
                    parent, acc = fr.parentJoint, fr.placement * pin.SE3(att.offset)
                rows: list[tuple[int, int, float]] = []  # (idx_v, column, value)
                dyn_before: Fixed | None = None
                dyn_after = pin.SE3.Identity()
                for it in _merge_fixed(_cancel_inverse_pairs(items)):
                    if isinstance(it, Fixed):
                        if it.mutable:
                            if dyn_before is not None:
                                raise ValueError("two mutable offsets without a motion between them")
                            dyn_before, dyn_after = it, pin.SE3.Identity()
                        elif dyn_before is not None:
                            dyn_after = dyn_after * pin.SE3(it.T)
                        else:
                            acc = acc * pin.SE3(it.T)
                        continue
                    blk, col = index[it.coordinate]
                    c = n + (0 if blk == 0 else 6) + col
                    if isinstance(it, Arc):
                        jm = pin.JointModelPlanar()
                    else:
                        jm = getattr(pin, f"JointModel{'P' if it.kind == 'T' else 'R'}{'XYZ'[it.axis]}")()
                    jid = self.model.addJoint(parent, jm, acc if dyn_before is None else pin.SE3.Identity(),
                                              f"virtual_{lm.loop.name}_{len(self.model.names)}")
                    if dyn_before is not None:
                        self._dynamic.append(("joint", jid, acc, dyn_before, dyn_after))
                        dyn_before = None
                    jmod = self.model.joints[jid]
                    if isinstance(it, Arc):
                        pending_arcs.append((jmod.idx_q, it, len(maps), c, jmod.idx_v, lm))
                        rows.append((jmod.idx_v, c, it.sign))
                    else:
                        self._motions.append((jmod.idx_q, it.sign, blk, col, lm))
                        rows.append((jmod.idx_v, c, it.sign))
                    parent, acc = jid, pin.SE3.Identity()
                frame_pl = acc if dyn_before is None else pin.SE3.Identity()
                fid_end = self.model.addFrame(pin.Frame(f"virtual_{lm.loop.name}_end{len(ends)}", parent,
                                                        frame_pl, pin.FrameType.OP_FRAME))
                if dyn_before is not None:
                    self._dynamic.append(("frame", fid_end, acc, dyn_before, dyn_after))
                ends.append(fid_end)
                maps.append(rows)
            self._ends.append((ends[0], ends[1]))
            self._maps.append(maps)
        self.data = self.model.createData()
        # offsets around a mutable one that are exactly the identity (the usual case): not multiplied
        eye = np.eye(4)
        self._dynamic = [(kind, ident, None if np.array_equal(A.homogeneous, eye) else A, fx,
                          None if np.array_equal(B.homogeneous, eye) else B)
                         for kind, ident, A, fx, B in self._dynamic]
        nv = self.model.nv
        # mapping matrices nv x (n + 6 + nu): robot joints -> J_q columns (contract order), motions -> J_f, J_u
        self._M: list[tuple[np.ndarray, np.ndarray]] = []
        for maps in self._maps:
            pair = []
            for rows in maps:
                M = np.zeros((nv, ncol))
                M[scene._v_idx, np.arange(n)] = 1.0  # J_q = J_o1 - J_o2: both sides carry their robot's columns
                for iv, c, sgn in rows:
                    M[iv, c] += sgn
                pair.append(M)
            self._M.append((pair[0], pair[1]))
        for idx_q, arc, side, c, idx_v, lm in pending_arcs:
            li = self.models.index(lm)
            src = 6 * li + lm.names.index(arc.coordinate) if arc.coordinate in lm.names else \
                6 * len(self.models) + list(uncertainty).index(arc.coordinate)
            self._arcs.append((idx_q, arc, self._M[li][side], idx_v, c, src, lm, side))
        self.q = pin.neutral(self.model)
        self._q_robot = scene._q_idx
        L = len(self.models)
        # In the WORLD convention a joint's Jacobian column is the same for every frame it supports, so
        # all loops come from Pinocchio's joint Jacobian data.J (6 x nv) and one mapping per loop:
        # [J_q | J_f | J_u] = data.J (S1 M1 - S2 M2), S = the joints supporting each end frame
        for i, (e1, e2) in enumerate(self._ends):
            for side, e in enumerate((e1, e2)):
                support = np.zeros(nv, dtype=bool)
                for j in self.model.supports[self.model.frames[e].parentJoint][1:]:
                    jm = self.model.joints[j]
                    support[jm.idx_v:jm.idx_v + jm.nv] = True
                self._M[i][side][~support] = 0.0
        self._Mcat = np.zeros((nv, L, ncol))
        self._loop_arcs = []
        for a in self._arcs:
            li, side = self.models.index(a[6]), a[7]
            self._loop_arcs.append((a[0], a[1], li, 1.0 if side == 0 else -1.0, a[3], a[4], a[5]))
        for i, (M1, M2) in enumerate(self._M):
            self._Mcat[:, i, :] = M1 - M2
        self._Mflat = self._Mcat.reshape(nv, L * ncol)
        self._ncol = ncol
        self._Jf_out: np.ndarray | None = None
        self._rhs_out: np.ndarray | None = None
        # the same mapping per loop with the columns in a task's buffer order [J_q | J_u | e | J_f]
        # (e, the closure error, written after the product): one batched product fills it in place
        self._col = np.empty(ncol, dtype=int)
        self._col[:n] = np.arange(n)
        self._col[n:n + 6] = n + nu + 1 + np.arange(6)
        self._col[n + 6:] = n + np.arange(nu)
        self._M3 = np.zeros((L, nv, n + nu + 1 + 6))
        self._M3[:, :, self._col] = self._Mcat.transpose(1, 0, 2)
        self._buf: np.ndarray | None = None
        self._end_refs: tuple | None = None  # (data, [(oMf[e1], oMf[e2]) per loop])
        mq = np.array([m[0] for m in self._motions], dtype=int)
        self._mq = mq
        self._msign = np.array([m[1] for m in self._motions])
        # source of each motion's value in [chi_f of all loops | chi_u]
        L = len(self.models)
        self._msrc = np.array([(6 * self.models.index(m[4]) + m[3]) if m[2] == 0 else 6 * L + m[3]
                               for m in self._motions], dtype=int)
        self._src = np.zeros(6 * L + nu)

    def evaluate(self, chi_f: np.ndarray, chi_u: np.ndarray) -> None:
        """All loops at the scene's ``q`` and these coordinates: each :class:`LoopModel`'s ``J_q``,
        ``J_f``, ``J_u``, poses and closure error (written into its arrays)."""
        L = len(self.models)
        src = self._src
        src[:6 * L] = chi_f
        src[6 * L:] = chi_u
        q = self.q
        q[self._q_robot] = self.scene.q
        q[self._mq] = self._msign * src[self._msrc]
        for idx_q, arc, li, side_sign, idx_v, c, si in self._loop_arcs:
            # the planar joint's q = (x, y, cos, sin) of the exact arc
            q[idx_q:idx_q + 4] = arc_planar(arc.sign * float(src[si]), arc.kappa)
            self._Mcat[idx_v + 2, li, c] = self._M3[li, idx_v + 2, self._col[c]] = side_sign * arc.sign * arc.kappa
        for kind, ident, A, fx, B in self._dynamic:
            pl = pin.SE3(fx.T)
            if A is not None:
                pl = A * pl
            if B is not None:
                pl = pl * B
            if kind == "joint":
                self.model.jointPlacements[ident] = pl
            else:
                self.model.frames[ident].placement = pl
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        n, nu = self.n, self.nu
        L = len(self.models)
        if self._buf is not None:
            # every loop at once, straight into the task's buffer: (6, nv) @ (L, nv, .) -> (L, 6, .)
            buf = self._buf
            np.matmul(data.J, self._M3, out=buf)
            ends = self._end_refs
            if ends is None or ends[0] is not data:
                # references into data.oMf (Pinocchio returns the vector's own elements, updated in
                # place by updateFramePlacements): no lookups per step; made anew for a new data
                oMf = data.oMf
                ends = self._end_refs = (data, [(oMf[e1], oMf[e2]) for e1, e2 in self._ends])
            log6, ie = pin.log6, n + nu
            for i, (T1, T2) in enumerate(ends[1]):
                buf[i, :, ie] = log6(T1 * T2.inverse()).vector
            return
        # every loop at once: (6, nv) @ (nv, L (n + 6 + nu)) -> (L, 6, n + 6 + nu)
        J = (data.J @ self._Mflat).reshape(6, L, self._ncol).transpose(1, 0, 2)
        if self._Jf_out is not None:
            self._Jf_out[:] = J[:, :, n:n + 6]
            self._rhs_out[:, :, :n] = J[:, :, :n]
            self._rhs_out[:, :, n:n + nu] = J[:, :, n + 6:]
            oMf, rhs, log6 = data.oMf, self._rhs_out, pin.log6
            for i, (e1, e2) in enumerate(self._ends):
                rhs[i, :, -1] = log6(oMf[e1] * oMf[e2].inverse()).vector
            return
        for i, (lm, (e1, e2)) in enumerate(zip(self.models, self._ends, strict=True)):
            lm.J_q[:] = J[i, :, :n]
            lm.J_f[:] = J[i, :, n:n + 6]
            lm.J_u[:] = J[i, :, n + 6:]
            lm.closure_error[:] = pin.log6(data.oMf[e1] * data.oMf[e2].inverse()).vector

    def bind(self, J_f: np.ndarray, rhs: np.ndarray) -> None:
        """Write straight into a task's stacked buffers ``J_f`` (L, 6, 6) and ``[J_q | J_u | e]``
        (L, 6, n + nu + 1), which the loop models' arrays are views of."""
        self._Jf_out, self._rhs_out = J_f, rhs

    def bind_buffer(self, buf: np.ndarray) -> None:
        """Write into one buffer ``(L, 6, n + nu + 1 + 6)`` = ``[J_q | J_u | e | J_f]`` per loop (a task's
        ``[J_q | J_u | e]`` and ``J_f`` are views of it): no copies after the product."""
        shape = (len(self.models), 6, self.n + self.nu + 7)
        if buf.shape != shape:
            raise ValueError(f"bind_buffer: expected shape {shape}, got {buf.shape}")
        self._buf = buf

    def poses(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """``(T_path, T_o2path)`` of loop ``i`` at the last evaluation."""
        e1, e2 = self._ends[i]
        return self.data.oMf[e1].homogeneous, self.data.oMf[e2].homogeneous
