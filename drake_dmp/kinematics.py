"""Position inverse kinematics in numpy: damped least squares with null-space posture control.

:class:`SerialChainKinematics` gives such an ``fk`` / ``jacobian`` pair for a point of any
serial chain of revolute and prismatic joints of a MultibodyPlant (read once from the plant's
joint frames, then numpy only). :func:`point_jacobians` and :func:`grasp_posture_ik` use the
plant itself (its Jacobians; Drake's InverseKinematics).

Generic: the robot enters only through a forward kinematics ``fk(theta) -> p`` and its
translational Jacobian ``jacobian(theta) -> J = dp/dtheta``, both vectorized over leading batch
dimensions (``theta`` (..., dof) -> ``p`` (..., 3), ``J`` (..., 3, dof)), such as
:func:`drake_dmp.robots.hoap3_arm_fk` and :func:`drake_dmp.robots.hoap3_arm_jacobian`.

The iteration (Nakamura 1991; damping after Maciejewski and Klein 1988) is::

    e        = p_target - fk(theta)
    J+       = J^T (J J^T + lambda^2 I)^-1
    dtheta   = J+ e + (I - J+ J) k (theta_rest - theta)          k = posture_gain
    theta   <- theta + dtheta        (step clipped to max_step)

``lambda^2 = damping^2 (1 - (sigma_min / singular_threshold)^2)`` only when the smallest singular
value of J is below ``singular_threshold`` (0 elsewhere), so away from singularities the task
step is an exact Gauss-Newton step and the null-space projector is exact.

The redundancy rule. The iteration stops only when both the task error ``||e||`` and the
null-space step ``||(I - J+ J)(theta_rest - theta)||`` are below their tolerances. The second
condition says that ``theta_rest - theta`` lies in the row space of J: theta is a stationary
point of ``||theta - theta_rest||`` on the self-motion manifold ``{theta : fk(theta) = p}``,
i.e. locally the IK solution closest to the rest posture. That solution is a smooth function of
the target alone (on one branch), so a path tracked by warm starts, or a target solved from a
nearby initial guess, gets the same joints wherever it is approached from. This is what the
paper's "inverse kinematics that selected a specific kinematic solution" needs: the goal joint
configuration must be a function of the Cartesian query for GPR to learn it.

Failures raise :class:`IKError` (a ``ValueError``) naming the sample index: a target that the
iteration cannot reach to ``tol`` within ``max_iter`` (unreachable or singular), a redundancy
resolution that did not settle, a solution outside the joint limits, or (for paths) a jump
between consecutive samples larger than ``max_joint_step`` (a switch of IK branch).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.tree import JacobianWrtVariable, PrismaticJoint, RevoluteJoint, WeldJoint
from pydrake.solvers import Solve

from drake_dmp.robots import hoap3_arm_fk, hoap3_arm_jacobian, hoap3_arm_limits

__all__ = ["IKError", "solve_position_ik", "track_path_ik", "SerialChainKinematics", "point_jacobians",
           "grasp_posture_ik", "hoap3_fk", "hoap3_jacobian", "hoap3_ik", "hoap3_track_path"]


class IKError(ValueError):
    """Inverse kinematics failed; ``index`` is the (flat) target or path sample index."""

    def __init__(self, message: str, *, index: int | None = None, target=None):
        super().__init__(message)
        self.index = index
        self.target = None if target is None else np.asarray(target, dtype=float)


def _check_limits(limits, dof: int) -> np.ndarray | None:
    if limits is None:
        return None
    limits = np.asarray(limits, dtype=float)
    if limits.shape != (dof, 2):
        raise ValueError(f"limits must have shape ({dof}, 2) [lower, upper], got {limits.shape}")
    if np.any(np.isnan(limits)):
        j = int(np.argmax(np.isnan(limits).any(axis=1)))
        raise ValueError(f"limits row {j} is NaN: {limits[j]} (use -inf / inf for an unbounded joint)")
    if np.any(limits[:, 0] > limits[:, 1]):
        j = int(np.argmax(limits[:, 0] > limits[:, 1]))
        raise ValueError(f"limits row {j}: lower {limits[j, 0]} > upper {limits[j, 1]}")
    return limits


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.6g}" for x in np.ravel(v)) + ")"


def solve_position_ik(p_target, *, fk: Callable, jacobian: Callable, theta_init,
                      theta_rest=None, limits=None, posture_gain: float = 0.5,
                      tol: float = 1e-10, null_tol: float = 1e-9, max_iter: int = 500,
                      damping: float = 1e-2, singular_threshold: float = 1e-2,
                      max_step: float = 0.3, limit_tol: float = 1e-9,
                      index_offset: int = 0, index_name: str = "target") -> np.ndarray:
    """Joint angles that put the point at ``p_target``, closest (locally) to ``theta_rest``.

    Vectorized: ``p_target`` (..., 3) and ``theta_init`` (..., dof) broadcast against each
    other; every target is solved independently (one batched iteration).

    Args:
        p_target: target position(s), shape (..., 3), in the frame of ``fk``.
        fk, jacobian: forward kinematics and translational Jacobian (see the module docstring).
        theta_init: initial guess(es) (..., dof); it selects the IK branch.
        theta_rest: rest posture of the null-space term (dof,) or (..., dof); defaults to
            ``theta_init``. The solution is the IK solution locally closest to it.
        limits: optional joint ranges (dof, 2) [lower, upper]; a solution outside raises.
        posture_gain: k in (0, 1], the fraction of the null-space step taken per iteration.
        tol: position tolerance (m) on ``||p_target - fk(theta)||``.
        null_tol: tolerance (rad) on the null-space step (the redundancy resolution).
        max_iter: iteration limit.
        damping, singular_threshold: damped least squares near singularities (module docstring).
        max_step: clip of ``||dtheta||`` per iteration (rad).
        limit_tol: slack (rad) allowed on the joint limits.
        index_offset, index_name: how error messages name the targets (``index_name`` and the
            flat index plus ``index_offset``); used by :func:`track_path_ik`.

    Returns:
        theta, shape (..., dof).

    Raises:
        IKError: a target is not reached to ``tol`` within ``max_iter`` (unreachable), the
            redundancy resolution does not settle, or a solution violates the limits.
        ValueError: bad arguments.
    """
    p_target = np.asarray(p_target, dtype=float)
    theta_init = np.asarray(theta_init, dtype=float)
    if p_target.ndim == 0 or p_target.shape[-1] != 3:
        raise ValueError(f"p_target must have shape (..., 3), got {p_target.shape}")
    if theta_init.ndim == 0:
        raise ValueError("theta_init must have shape (..., dof)")
    dof = theta_init.shape[-1]
    if not (0 < posture_gain <= 1):
        raise ValueError(f"posture_gain must be in (0, 1], got {posture_gain!r}")
    if not (tol > 0 and null_tol > 0 and max_iter >= 1 and max_step > 0):
        raise ValueError("tol, null_tol, max_step must be positive and max_iter >= 1")
    if isinstance(max_iter, bool) or int(max_iter) != max_iter:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    max_iter = int(max_iter)
    for name, value in (("damping", damping), ("singular_threshold", singular_threshold),
                        ("limit_tol", limit_tol)):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    for name, arr in (("p_target", p_target), ("theta_init", theta_init)):
        if not np.all(np.isfinite(arr)):
            index = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
            raise ValueError(f"{name}{list(index)} is not finite ({arr[index]})")
    limits = _check_limits(limits, dof)
    batch = np.broadcast_shapes(p_target.shape[:-1], theta_init.shape[:-1])
    p = np.broadcast_to(p_target, batch + (3,)).reshape(-1, 3)
    theta = np.broadcast_to(theta_init, batch + (dof,)).reshape(-1, dof).copy()
    if theta_rest is None:
        rest = theta.copy()
    else:
        rest = np.asarray(theta_rest, dtype=float)
        if rest.shape[-1:] != (dof,) or not np.all(np.isfinite(rest)):
            raise ValueError(f"theta_rest must be finite with shape (..., {dof}), got {rest.shape}")
        rest = np.broadcast_to(rest, batch + (dof,)).reshape(-1, dof)
    n = p.shape[0]

    def label(i: int) -> int:
        return int(i) + index_offset

    eye3 = np.eye(3)
    eye_dof = np.eye(dof)
    active = np.ones(n, dtype=bool)  # not yet converged
    err_norm = np.full(n, np.inf)
    null_norm = np.full(n, np.inf)
    for iteration in range(max_iter + 1):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        th = theta[idx]
        e = p[idx] - np.asarray(fk(th)).reshape(-1, 3)
        J = np.asarray(jacobian(th)).reshape(-1, 3, dof)
        sigma_min = np.linalg.svd(J, compute_uv=False)[:, -1]
        lam2 = np.where(sigma_min < singular_threshold,
                        damping ** 2 * (1.0 - (sigma_min / singular_threshold) ** 2), 0.0)
        JJt = J @ np.swapaxes(J, 1, 2) + lam2[:, None, None] * eye3
        # J+ = J^T (J J^T + lambda^2 I)^-1, via a solve (JJt is symmetric).
        Jpinv = np.swapaxes(np.linalg.solve(JJt, J), 1, 2)  # (k, dof, 3)
        null_proj = eye_dof - Jpinv @ J
        step_task = np.einsum("kij,kj->ki", Jpinv, e)
        step_null = np.einsum("kij,kj->ki", null_proj, rest[idx] - th)
        err_norm[idx] = np.linalg.norm(e, axis=1)
        null_norm[idx] = np.linalg.norm(step_null, axis=1)
        done = (err_norm[idx] <= tol) & (null_norm[idx] <= null_tol)
        active[idx[done]] = False
        if iteration == max_iter:
            break
        go = ~done
        step = step_task[go] + posture_gain * step_null[go]
        size = np.linalg.norm(step, axis=1, keepdims=True)
        step *= np.minimum(1.0, max_step / np.maximum(size, 1e-300))
        theta[idx[go]] = th[go] + step
        if not np.all(np.isfinite(theta[idx[go]])):
            bad = idx[go][np.flatnonzero(~np.all(np.isfinite(theta[idx[go]]), axis=1))[0]]
            raise IKError(f"IK diverged at {index_name} {label(bad)} {_fmt(p[bad])}", index=label(bad),
                          target=p[bad])
    if np.any(active):
        fail = np.flatnonzero(active)
        unreached = fail[err_norm[fail] > tol]
        if unreached.size:
            i = unreached[np.argmax(err_norm[unreached])]
            raise IKError(
                f"IK: {index_name} {label(i)} {_fmt(p[i])} is unreachable (or singular): residual "
                f"{err_norm[i]:.3g} m > tol {tol:g} after {max_iter} iterations"
                + (f"; {unreached.size} {index_name}s failed" if unreached.size > 1 else ""),
                index=label(i), target=p[i])
        i = fail[np.argmax(null_norm[fail])]
        raise IKError(
            f"IK: redundancy resolution at {index_name} {label(i)} {_fmt(p[i])} did not settle: "
            f"null-space step {null_norm[i]:.3g} rad > null_tol {null_tol:g} after {max_iter} "
            "iterations (raise max_iter or posture_gain)", index=label(i), target=p[i])
    if limits is not None:
        below = theta < limits[:, 0] - limit_tol
        above = theta > limits[:, 1] + limit_tol
        bad = below | above
        if np.any(bad):
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise IKError(
                f"IK: the solution for {index_name} {label(i)} {_fmt(p[i])} violates the limits of "
                f"joint {j}: {theta[i, j]:.6g} rad not in [{limits[j, 0]:.6g}, "
                f"{limits[j, 1]:.6g}]", index=label(i), target=p[i])
    return theta.reshape(batch + (dof,))


def track_path_ik(path, *, fk: Callable, jacobian: Callable, theta_start, theta_rest=None,
                  limits=None, posture_gain: float = 0.5, tol: float = 1e-10,
                  null_tol: float = 1e-9, max_iter: int = 500, coarse_step: float = 0.005,
                  max_joint_step: float = 0.05, **solver_kwargs) -> np.ndarray:
    """Joint trajectory along a Cartesian path, warm-started sample by sample from one start.

    Every sample gets the solution of the same redundancy rule (locally closest to
    ``theta_rest``, default ``theta_start``), continued from ``theta_start`` along the path, so
    paths that share the start configuration share one consistent IK solution.

    Implementation: the samples about ``coarse_step`` metres apart along the path (always the
    first and the last) are solved one after another, each warm-started from the previous
    solution (the first from ``theta_start``); then all samples are solved in one batch,
    each started from the joint-space interpolation of its neighbouring coarse solutions. The
    result is checked for continuity: consecutive samples may differ by at most
    ``max_joint_step`` (rad, infinity norm), otherwise the path crossed to another branch.

    Args:
        path: points (n, 3) in the frame of ``fk``.
        theta_start: start configuration (dof,), the warm start of the first sample.
        theta_rest: rest posture of the redundancy rule (defaults to ``theta_start``).
        limits, posture_gain, tol, null_tol, max_iter, solver_kwargs: as in
            :func:`solve_position_ik`.
        coarse_step: spacing (m) of the sequential warm-start pass.
        max_joint_step: continuity bound between consecutive samples (rad).

    Returns:
        theta, shape (n, dof).

    Raises:
        IKError: naming the path sample index that is unreachable, violates a joint limit, or
            breaks continuity.
    """
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or path.shape[0] < 1:
        raise ValueError(f"path must have shape (n, 3), got {path.shape}")
    if not np.all(np.isfinite(path)):
        i = int(np.argmax(~np.all(np.isfinite(path), axis=1)))
        raise ValueError(f"path sample {i} is not finite: {path[i]}")
    theta_start = np.asarray(theta_start, dtype=float).reshape(-1)
    if not np.all(np.isfinite(theta_start)):
        j = int(np.argmax(~np.isfinite(theta_start)))
        raise ValueError(f"theta_start[{j}] is not finite: {theta_start}")
    rest = theta_start if theta_rest is None else np.asarray(theta_rest, dtype=float).reshape(-1)
    if rest.shape != theta_start.shape:
        raise ValueError(f"theta_rest {rest.shape} must match theta_start {theta_start.shape}")
    if not (coarse_step > 0 and max_joint_step > 0):
        raise ValueError("coarse_step and max_joint_step must be positive")
    kwargs = dict(fk=fk, jacobian=jacobian, theta_rest=rest, limits=limits,
                  posture_gain=posture_gain, tol=tol, null_tol=null_tol, max_iter=max_iter,
                  index_name="path sample", **solver_kwargs)
    n = path.shape[0]
    # Coarse indices: about coarse_step apart in arc length.
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    coarse = [0]
    for i in range(1, n):
        if arc[i] - arc[coarse[-1]] >= coarse_step:
            coarse.append(i)
    if coarse[-1] != n - 1:
        coarse.append(n - 1)
    coarse = np.asarray(coarse)
    theta_coarse = np.empty((coarse.size, theta_start.size))
    guess = theta_start
    for c, i in enumerate(coarse):
        try:
            new = solve_position_ik(path[i], theta_init=guess, index_offset=int(i), **kwargs)
        except IKError:
            # Locate the first failing sample since the last good one (the error names it).
            prev = int(coarse[c - 1]) if c > 0 else -1
            # If every sample succeeds with these closer warm starts, go on from the last one.
            new = guess
            for j in range(prev + 1, int(i) + 1):
                new = solve_position_ik(path[j], theta_init=new, index_offset=j, **kwargs)
        guess = new
        if c > 0 and np.max(np.abs(guess - theta_coarse[c - 1])) > max_joint_step * max(
                1, i - coarse[c - 1]):
            raise IKError(f"IK path: joint jump of {np.max(np.abs(guess - theta_coarse[c - 1])):.3g} "
                          f"rad between path samples {coarse[c - 1]} and {i} (another IK branch?)",
                          index=int(i), target=path[i])
        theta_coarse[c] = guess
    if n == 1:
        return theta_coarse
    init = np.column_stack([np.interp(np.arange(n), coarse, theta_coarse[:, j])
                            for j in range(theta_start.size)])
    init[coarse] = theta_coarse
    theta = solve_position_ik(path, theta_init=init, **kwargs)
    jumps = np.max(np.abs(np.diff(theta, axis=0)), axis=1)
    if np.any(jumps > max_joint_step):
        i = int(np.argmax(jumps > max_joint_step))
        raise IKError(f"IK path: joint jump of {jumps[i]:.3g} rad between path samples {i} and {i + 1} "
                      f"> max_joint_step {max_joint_step:g} (another IK branch?)",
                      index=i + 1, target=path[i + 1])
    return theta


# --------------------------------------------------------------------------------------------
# Forward kinematics and Jacobian of a serial chain, read from a MultibodyPlant
# --------------------------------------------------------------------------------------------


def _rotation_about(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) about the unit ``axis`` by ``angle`` (...) (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    R = np.empty(np.shape(angle) + (3, 3))
    R[..., 0, 0] = c + x * x * C
    R[..., 0, 1] = x * y * C - z * s
    R[..., 0, 2] = x * z * C + y * s
    R[..., 1, 0] = y * x * C + z * s
    R[..., 1, 1] = c + y * y * C
    R[..., 1, 2] = y * z * C - x * s
    R[..., 2, 0] = z * x * C - y * s
    R[..., 2, 1] = z * y * C + x * s
    R[..., 2, 2] = c + z * z * C
    return R


class SerialChainKinematics:
    """Vectorized forward kinematics and translational Jacobian of a point Q of a serial chain
    of a MultibodyPlant, in numpy (for :func:`solve_position_ik` / :func:`track_path_ik`, and
    wherever the plant's per-configuration calls would cost too much).

    The chain is the path of joints from the world to the body of frame F (``frame_name``);
    its revolute and prismatic joints are the chain's coordinates q (``dof`` of them, in
    order from the world out: ``joints``), its weld joints fixed transforms; any other joint
    (floating, ball, planar, ...) is a ValueError. Q is the point ``p_FQ`` of F (default its
    origin). Read once from the finalized plant: each joint's frames F_j on its parent and M_j
    on its child, its axis (in F_j), and the fixed transforms of the welds. Then, for
    configurations q (..., dof):

    * ``fk(q)`` -> p_WQ (..., 3); ``jacobian(q)`` -> dp_WQ/dq (..., 3, dof) (column j:
      a_j x (p_WQ - o_j) for a revolute joint of world axis a_j through o_j, a_j for a prismatic
      one); ``pose(q)`` -> X_WF (..., 4, 4); ``frame_axis(q, axis)`` -> a direction fixed in F,
      in W.
    * ``position_indices``: where each coordinate is in the plant's q (``q_plant[...,
      kin.position_indices]`` gives the chain's q); ``lower`` / ``upper`` / ``limits``: the
      joints' position limits.

    They agree with the plant's ``CalcPointsPositions`` / ``CalcJacobianTranslationalVelocity``
    to round-off (tests/test_kinematics.py, on the iiwa and on a chain with a prismatic joint
    and welds). The last configuration's chain is cached (one entry, keyed by the bytes of q),
    so ``fk`` and ``jacobian`` of the same q cost one pass.
    """

    def __init__(self, plant, *, frame_name: str, p_FQ=(0.0, 0.0, 0.0), model_instance=None):
        who = "SerialChainKinematics"
        if not plant.is_finalized():
            raise ValueError(f"{who}: the plant must be finalized")
        has = (plant.HasFrameNamed(frame_name) if model_instance is None
               else plant.HasFrameNamed(frame_name, model_instance))
        if not has:
            raise ValueError(f"{who}: the plant has no frame named {frame_name!r}")
        frame = (plant.GetFrameByName(frame_name) if model_instance is None
                 else plant.GetFrameByName(frame_name, model_instance))
        context = plant.CreateDefaultContext()
        by_child = {}
        for index in plant.GetJointIndices():
            joint = plant.get_joint(index)
            by_child[joint.child_body().index()] = joint
        path, body = [], frame.body()
        while body.index() != plant.world_body().index():
            joint = by_child.get(body.index())
            if joint is None:  # pragma: no cover (a finalized plant joins every body)
                raise ValueError(f"{who}: body {body.name()!r} has no inboard joint")
            path.append(joint)
            body = joint.parent_body()
        path.reverse()
        joints = []
        for joint in path:
            if isinstance(joint, (RevoluteJoint, PrismaticJoint)):
                joints.append(joint)
            elif not isinstance(joint, WeldJoint):
                raise ValueError(f"{who}: joint {joint.name()!r} ({joint.type_name()}) between the world and "
                                 f"{frame_name!r} is not revolute, prismatic or a weld")
        if not joints:
            raise ValueError(f"{who}: no revolute or prismatic joint between the world and {frame_name!r}")
        self.joints = tuple(joint.name() for joint in joints)
        self.dof = len(joints)
        self.position_indices = np.array([joint.position_start() for joint in joints])
        base = joints[0].parent_body()
        self._X_WBase = base.body_frame().CalcPoseInWorld(context).GetAsMatrix4()
        self._X_PF, self._X_MC, self._axes, self._prismatic, self._X_between = [], [], [], [], []
        previous = None
        for joint in joints:
            if previous is not None:
                # Welds between the previous joint's child and this joint's parent (constant).
                same = joint.parent_body().index() == previous.index()
                self._X_between.append(None if same else plant.CalcRelativeTransform(
                    context, previous.body_frame(), joint.parent_body().body_frame()).GetAsMatrix4())
            prismatic = isinstance(joint, PrismaticJoint)
            axis = joint.translation_axis() if prismatic else joint.revolute_axis()
            self._X_PF.append(joint.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix4())
            self._X_MC.append(joint.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4())
            self._axes.append(np.asarray(axis, dtype=float))
            self._prismatic.append(prismatic)
            previous = joint.child_body()
        self._X_between.append(None)
        X_LastF = plant.CalcRelativeTransform(context, previous.body_frame(), frame)
        p_FQ = np.asarray(p_FQ, dtype=float)
        if p_FQ.shape != (3,) or not np.all(np.isfinite(p_FQ)):
            raise ValueError(f"{who}: p_FQ must be 3 finite numbers, got {p_FQ}")
        self._X_LastF = X_LastF.GetAsMatrix4()
        self._p_LastQ = (X_LastF.translation() if not p_FQ.any() else X_LastF.multiply(p_FQ)).copy()
        self._frame_rotation = X_LastF.rotation().matrix().copy()
        # Revolute joints about +-z of their frame: only two columns of the pose change.
        self._z_sign = [float(a[2]) if (not pr and np.allclose(a[:2], 0.0)) else 0.0
                        for a, pr in zip(self._axes, self._prismatic)]
        self._any_prismatic = any(self._prismatic)
        self._cache_key, self._cache = None, None
        self.lower = np.array([joint.position_lower_limits()[0] for joint in joints])
        self.upper = np.array([joint.position_upper_limits()[0] for joint in joints])

    @property
    def limits(self) -> np.ndarray:
        """Joint position limits (dof, 2) [lower, upper] (rad or m)."""
        return np.column_stack([self.lower, self.upper])

    def _chain(self, q):
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (self.dof,):
            raise ValueError(f"SerialChainKinematics: q must have {self.dof} entries in its last axis "
                             f"({', '.join(self.joints)}), got shape {q.shape}")
        key = (q.shape, q.tobytes())
        if self._cache_key == key:
            return self._cache
        X = np.broadcast_to(self._X_WBase, q.shape[:-1] + (4, 4)).copy()
        axes_W, origins_W = [], []
        for i in range(self.dof):
            X = X @ self._X_PF[i]  # joint frame F_i on the parent (= its mobilizer frame)
            axes_W.append(X[..., :3, :3] @ self._axes[i])
            origins_W.append(X[..., :3, 3].copy())
            sign = self._z_sign[i]
            if self._prismatic[i]:
                X[..., :3, 3] = X[..., :3, 3] + axes_W[-1] * q[..., i, None]
            elif sign != 0.0:
                c, s = np.cos(q[..., i])[..., None], sign * np.sin(q[..., i])[..., None]
                x0, x1 = X[..., :, 0].copy(), X[..., :, 1]
                X[..., :, 0] = c * x0 + s * x1
                X[..., :, 1] = c * x1 - s * x0
            else:
                J = np.zeros(q.shape[:-1] + (4, 4))
                J[..., :3, :3] = _rotation_about(self._axes[i], q[..., i])
                J[..., 3, 3] = 1.0
                X = X @ J
            X = X @ self._X_MC[i]
            if self._X_between[i] is not None:
                X = X @ self._X_between[i]
        p = X[..., :3, :3] @ self._p_LastQ + X[..., :3, 3]
        self._cache_key = key
        self._cache = (p, X, np.stack(axes_W, axis=-2), np.stack(origins_W, axis=-2))
        return self._cache

    def fk(self, q) -> np.ndarray:
        """Point position p_WQ (..., 3) for joints q (..., dof)."""
        return self._chain(q)[0].copy()

    def pose(self, q) -> np.ndarray:
        """Pose X_WF (..., 4, 4) of the frame F."""
        return self._chain(q)[1] @ self._X_LastF

    def frame_axis(self, q, axis=(1.0, 0.0, 0.0)) -> np.ndarray:
        """A direction fixed in F (default its +x), expressed in W: (..., 3)."""
        return self._chain(q)[1][..., :3, :3] @ self._frame_rotation @ np.asarray(axis, dtype=float)

    def jacobian(self, q) -> np.ndarray:
        """Translational Jacobian dp_WQ/dq (..., 3, dof)."""
        p, _, axes, origins = self._chain(q)
        J = np.cross(axes, p[..., None, :] - origins)
        if self._any_prismatic:
            J[..., self._prismatic, :] = axes[..., self._prismatic, :]
        return np.swapaxes(J, -1, -2)


# --------------------------------------------------------------------------------------------
# With the plant
# --------------------------------------------------------------------------------------------


def point_jacobians(plant, q, *, frame_name: str, p_FQ=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Translational Jacobians dp_WQ/dv (n, 3, nv) of the point Q (``p_FQ``, m, in frame
    ``frame_name``) of a finalized ``plant`` at its configurations ``q`` (n, nq), from the plant's
    ``CalcJacobianTranslationalVelocity`` (expressed in world; m/rad for revolute joints). E.g.
    the map J^T from a force at Q to joint torques (:func:`drake_dmp.analysis.point_force_from_torques`)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.ndim != 2 or q.shape[1] != plant.num_positions():
        raise ValueError(f"point_jacobians: q must be (n, {plant.num_positions()}) (the plant's positions), "
                         f"got {q.shape}")
    if not plant.HasFrameNamed(frame_name):
        raise ValueError(f"point_jacobians: the plant has no frame named {frame_name!r}")
    world, frame, context = plant.world_frame(), plant.GetFrameByName(frame_name), plant.CreateDefaultContext()
    out = np.empty((len(q), 3, plant.num_velocities()))
    for i, qi in enumerate(q):
        plant.SetPositions(context, qi)
        out[i] = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, frame,
                                                         np.asarray(p_FQ, dtype=float), world, world)
    return out


def grasp_posture_ik(plant, *, frame_name: str, p_WQ, axis_F, direction_W, max_angle: float, q_nominal,
                     kin: SerialChainKinematics | None = None) -> np.ndarray:
    """The configuration (nq,) of ``plant`` closest to ``q_nominal`` that puts the origin of frame
    ``frame_name`` at ``p_WQ`` (m) with its axis ``axis_F`` (in F) within ``max_angle`` (rad) of
    ``direction_W`` (in world): a grasp posture with an approach direction. Drake's
    InverseKinematics (quadratic cost ||q - q_nominal||^2, started at ``q_nominal``); with
    ``kin`` (the :class:`SerialChainKinematics` of the same point, all the plant's positions) the
    solution is polished by :func:`solve_position_ik` with itself as the rest posture (so that
    posture is a fixed point of that IK's redundancy rule). ValueError naming the frame, the point
    and the solver's result if no such posture is found.
    """
    p = np.asarray(p_WQ, dtype=float)
    nominal = np.asarray(q_nominal, dtype=float)
    ik, world = InverseKinematics(plant), plant.world_frame()
    frame = plant.GetFrameByName(frame_name)
    ik.AddPositionConstraint(frame, np.zeros(3), world, p, p)
    ik.AddAngleBetweenVectorsConstraint(frame, np.asarray(axis_F, dtype=float), world,
                                        np.asarray(direction_W, dtype=float), 0.0, float(max_angle))
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(plant.num_positions()), nominal, ik.q())
    prog.SetInitialGuess(ik.q(), nominal)
    result = Solve(prog)
    if not result.is_success():
        raise ValueError(f"grasp_posture_ik: no posture with frame {frame_name!r} at {p} and its axis {axis_F} "
                         f"within {max_angle:g} rad of {direction_W} (InverseKinematics: "
                         f"{result.get_solution_result()})")
    q = result.GetSolution(ik.q())
    if kin is None:
        return q
    return solve_position_ik(p, fk=kin.fk, jacobian=kin.jacobian, theta_init=q, theta_rest=q, limits=kin.limits)


# --------------------------------------------------------------------------------------------
# HOAP-3 right arm, in the CHEST frame C of drake_dmp.robots
# --------------------------------------------------------------------------------------------


def hoap3_fk(theta) -> np.ndarray:
    """Right-hand position ``p_CH`` (..., 3) in the CHEST frame for joints (..., 4)."""
    return hoap3_arm_fk(theta, side="right")


def hoap3_jacobian(theta) -> np.ndarray:
    """Translational Jacobian (..., 3, 4) of the right hand in the CHEST frame."""
    return hoap3_arm_jacobian(theta, side="right")


def hoap3_ik(p_CH, *, theta_init, theta_rest=None, limits="default", **kwargs) -> np.ndarray:
    """Right-arm joints (..., 4) that put the hand at ``p_CH`` (..., 3) (CHEST frame).

    ``limits="default"`` checks the HOAP-3 right-arm ranges (:func:`hoap3_arm_limits`);
    ``None`` checks none. Other arguments as in :func:`solve_position_ik`.
    """
    limits = hoap3_arm_limits("right") if isinstance(limits, str) and limits == "default" else limits
    return solve_position_ik(p_CH, fk=hoap3_fk, jacobian=hoap3_jacobian, theta_init=theta_init,
                             theta_rest=theta_rest, limits=limits, **kwargs)


def hoap3_track_path(path_CH, *, theta_start, theta_rest=None, limits="default",
                     **kwargs) -> np.ndarray:
    """Right-arm joint trajectory (n, 4) along a hand path (n, 3) in the CHEST frame
    (:func:`track_path_ik` with the HOAP-3 kinematics and, by default, its joint limits)."""
    limits = hoap3_arm_limits("right") if isinstance(limits, str) and limits == "default" else limits
    return track_path_ik(path_CH, fk=hoap3_fk, jacobian=hoap3_jacobian, theta_start=theta_start,
                         theta_rest=theta_rest, limits=limits, **kwargs)
