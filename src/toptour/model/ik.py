"""Numerical inverse kinematics for Cartesian task points, from several seeds.

A task point is a tool position (m) and, optionally, a tool orientation (a rotation matrix in
the base frame). :func:`inverse_kinematics` runs a damped least-squares (Levenberg-Marquardt)
iteration from many seeds at once, vectorized over the seeds in numpy, and returns the
*distinct* joint solutions that lie within the robot's joint limits. These are the candidate
configurations of the point (a six-axis arm with a full pose has up to 8 IK branches, a planar
two-link arm 2), what the search's several-configurations-per-point feature chooses from.

Residual, per seed: ``e = (p(q) - p*, w * log(R(q) R*^T))`` (position in m; orientation as a
rotation vector in rad, weighted by ``rotation_weight`` in m/rad), Jacobian
``(J_lin, w J_ang)`` from the robot. A position-only target needs only
:meth:`Robot.forward_kinematics` and :meth:`Robot.jacobian` (any robot); an orientation needs
``tool_pose`` and ``tool_jacobian`` (:class:`~toptour.robots.urdf.UrdfRobot`).

A target with fewer coordinates than the robot has joints (a 7-joint Panda and a full pose, a
six-axis arm and a position only) has a continuum of solutions, the *self-motion*. By default
(``redundancy="closest"``) each converged seed is then moved along its self-motion to the
configuration closest to the reference posture (Euclidean distance in joint space; the
reference is ``reference``, else the middle of the joint limits, 0 for unbounded joints): a
null-space projected Gauss-Newton descent of ``|q - q_ref|^2`` that keeps the task solved.
The answer is the local minimum of each IK branch found, so it no longer depends on the random
seeds (which only need to find the branches). ``self_motion=k`` adds ``k`` configurations per
branch sampled along the self-motion (steps of ``self_motion_step`` rad, alternately on either
side), for a search to choose from; ``redundancy="sample"`` returns the raw solutions, one per
converged seed, as before.

Revolute joints (``robot.revolute``) are shifted by multiples of 2 pi to the representative
inside the joint limits nearest the reference posture (or nearest 0: the (-pi, pi] value);
configurations that differ only by 2 pi in a joint (both inside wide limits such as +-2 pi) are
not enumerated separately, so that a joint path from one point to the next does not take the
long way round when the reference is near the task.
"""

from __future__ import annotations

import itertools

import numpy as np

from .._validate import as_choice, as_float_array, as_int, as_positive_float
from ..errors import ProblemError
from .robot import Robot


def _check_rotation(name: str, R) -> np.ndarray:
    R = as_float_array(name, R, shape=(3, 3))
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
        raise ProblemError(f"{name}: must be a rotation matrix (R^T R = I, det R = +1), got "
                           f"{R.tolist()}")
    return R


def _limits(robot: Robot):
    n = robot.n_dof
    lo = robot.position_lower if robot.position_lower is not None else np.full(n, -np.inf)
    hi = robot.position_upper if robot.position_upper is not None else np.full(n, np.inf)
    rev = robot.revolute if robot.revolute is not None else np.zeros(n, dtype=bool)
    return np.asarray(lo, float), np.asarray(hi, float), np.asarray(rev, bool)


def default_seeds(robot: Robot, n_seeds: int, rng: np.random.Generator) -> np.ndarray:
    """``n_seeds`` random configurations within the joint limits, shape (n_seeds, n).

    Sides without a limit are replaced by -pi / pi (revolute joints) or -1 / 1 m (prismatic).
    """
    lo, hi, rev = _limits(robot)
    wide = np.where(rev, np.pi, 1.0)
    a = np.where(np.isfinite(lo), lo, -wide)
    b = np.where(np.isfinite(hi), hi, wide)
    b = np.maximum(b, a)
    return rng.uniform(a, b, size=(int(n_seeds), robot.n_dof))


def wrap_into_limits(q, robot: Robot, center=None) -> tuple[np.ndarray, np.ndarray]:
    """Shift revolute joints by multiples of 2 pi to the representative nearest ``center``.

    Among ``q_j + 2 pi k`` (``|k| <= 2``) inside the joint limits, each revolute joint takes the
    one closest to ``center[j]`` (default 0, which is the (-pi, pi] representative when the
    limits contain it). Other joints are left as they are.

    Parameters
    ----------
    q : array (K, n)
    center : array (n,), optional

    Returns
    -------
    q : array (K, n)
        Shifted configurations.
    inside : bool array (K,)
        Whether each configuration is within the position limits.
    """
    lo, hi, rev = _limits(robot)
    q = np.array(q, dtype=float)
    c = np.zeros(q.shape[1]) if center is None else np.asarray(center, dtype=float)
    tol = 1e-12
    # the representative nearest the centre, then the candidates around it
    base = c + np.mod(q - c + np.pi, 2 * np.pi) - np.pi
    shifts = 2 * np.pi * np.arange(-2, 3)
    cand = base[..., None] + shifts  # (K, n, 5)
    fits = (cand >= lo[:, None] - tol) & (cand <= hi[:, None] + tol)
    dist = np.where(fits, np.abs(cand - c[:, None]), np.inf)
    best = np.take_along_axis(cand, np.argmin(dist, axis=2)[..., None], axis=2)[..., 0]
    any_fit = fits.any(axis=2)
    out = np.where(rev & any_fit, best, np.where(rev, base, q))
    inside = ((out >= lo - tol) & (out <= hi + tol)).all(axis=1)
    return out, inside


class _Target:
    """Residual and Jacobian of one IK target, vectorized over configurations (S, n)."""

    def __init__(self, robot: Robot, position, orientation, rotation_weight: float):
        self.robot = robot
        self.p = position
        self.R = orientation
        self.w = rotation_weight
        if orientation is not None and not (hasattr(robot, "tool_pose")
                                            and hasattr(robot, "tool_jacobian")):
            raise ProblemError(
                f"orientation: {type(robot).__name__} has no tool orientation (tool_pose / "
                "tool_jacobian); give positions only, or use a URDF robot")

    def residual(self, q):
        """(e (S, m), position error (S,) m, orientation error (S,) rad)."""
        if self.R is None:
            e = self.robot.forward_kinematics(q) - self.p
            return e, np.linalg.norm(e, axis=1), np.zeros(q.shape[0])
        R, p = self.robot.tool_pose(q)
        ep = p - self.p
        from scipy.spatial.transform import Rotation  # imported here: ~140 ms

        eo = Rotation.from_matrix(R @ self.R.T).as_rotvec()
        return (np.concatenate([ep, self.w * eo], axis=1), np.linalg.norm(ep, axis=1),
                np.linalg.norm(eo, axis=1))

    def jacobian(self, q):
        if self.R is None:
            return self.robot.jacobian(q)
        J = self.robot.tool_jacobian(q).copy()
        J[:, 3:] *= self.w
        return J


def _solve_lm(target: _Target, Q: np.ndarray, tol: float, max_iter: int):
    """Batched Levenberg-Marquardt from the rows of ``Q``; returns (Q, pos_err, rot_err)."""
    Q = Q.copy()
    e, ep, eo = target.residual(Q)
    cost = np.sum(e**2, axis=1)
    lam = np.full(Q.shape[0], 1e-3)
    n = Q.shape[1]
    for _ in range(max_iter):
        active = ((ep > tol) | (eo > tol)) & (lam < 1e12)
        if not active.any():
            break
        idx = np.flatnonzero(active)
        J = target.jacobian(Q[idx])
        JtJ = np.einsum("kmi,kmj->kij", J, J)
        g = np.einsum("kmi,km->ki", J, e[idx])
        scale = np.maximum(np.einsum("kii->k", JtJ) / n, 1e-12)
        H = JtJ + (lam[idx] * scale)[:, None, None] * np.eye(n)
        step = -np.linalg.solve(H, g[:, :, None])[:, :, 0]
        # keep a step from jumping across the workspace
        big = np.linalg.norm(step, axis=1)
        step *= np.minimum(1.0, 1.0 / np.maximum(big, 1e-300))[:, None]
        Qn = Q[idx] + step
        en, epn, eon = target.residual(Qn)
        cn = np.sum(en**2, axis=1)
        better = cn < cost[idx]
        acc = idx[better]
        Q[acc], e[acc], ep[acc], eo[acc], cost[acc] = (Qn[better], en[better], epn[better],
                                                       eon[better], cn[better])
        lam[acc] = np.maximum(lam[acc] / 3.0, 1e-9)
        lam[idx[~better]] *= 4.0
    return Q, ep, eo


def inverse_kinematics(robot: Robot, position, orientation=None, *, seeds=None,
                       n_seeds: int = 32, rng: np.random.Generator | None = None,
                       reference=None, tol: float = 1e-10, rotation_weight: float = 0.5,
                       max_iter: int = 200, distinct: float = 1e-6,
                       name: str = "position", redundancy: str = "closest",
                       self_motion: int = 0, self_motion_step: float = 0.25) -> np.ndarray:
    """All distinct joint solutions within the joint limits that reach a task point.

    Parameters
    ----------
    robot : Robot
    position : array (d,)
        Tool position (m), ``d`` = the robot's :meth:`~Robot.forward_kinematics` width.
    orientation : array (3, 3), optional
        Tool frame orientation in the base frame (columns: the tool's axes). None: position
        only.
    seeds : array (S, n), optional
        Extra starting configurations (rad / m), tried besides the random ones.
    n_seeds : int
        Random seeds drawn uniformly within the joint limits (see :func:`default_seeds`).
    rng : numpy.random.Generator, optional
        For the random seeds; default ``numpy.random.default_rng(0)`` (reproducible).
    reference : array (n,), optional
        A reference posture: also a seed, and the solutions are sorted by their distance to it
        (closest first).
    tol : float
        Convergence: position error (m) and orientation error (rad) at most ``tol``.
    rotation_weight : float
        Weight (m/rad) of the orientation residual against the position residual.
    max_iter : int
        Levenberg-Marquardt iterations per seed.
    distinct : float
        Solutions closer than this in every joint (rad / m) are one solution.
    name : str
        How the point is named in error messages.
    redundancy : {"closest", "sample"}
        For a redundant target (fewer task coordinates than joints): move each solution along
        its self-motion to the configuration closest to the reference posture (default), or
        keep the raw solutions (a random sample of the self-motion).
    self_motion : int
        Redundant targets with ``"closest"``: configurations added per branch, sampled along
        the self-motion at ``self_motion_step`` rad (joint-space distance) intervals.
    self_motion_step : float

    Returns
    -------
    array (k, n)
        The distinct solutions (k >= 1), revolute joints shifted by 2 pi towards the reference
        (see the module docstring), each within the joint limits; sorted by distance to
        ``reference`` when given (or, for a redundant target, to the posture reference),
        else in seed order.

    Raises
    ------
    ProblemError
        If no seed converges to a solution within the joint limits: the message names the
        point (``name``) and gives the closest approach.
    """
    n = robot.n_dof
    p = as_float_array(name, position, ndim=1)
    R = None if orientation is None else _check_rotation(f"{name} orientation", orientation)
    tol = as_positive_float("tol", tol)
    rng = np.random.default_rng(0) if rng is None else rng
    starts = [default_seeds(robot, n_seeds, rng)]
    ref = None
    if reference is not None:
        ref = as_float_array("reference", reference, shape=(n,))
        starts.insert(0, ref[None, :])
    if seeds is not None:
        starts.insert(0, as_float_array("seeds", seeds, ndim=2, shape=(None, n)))
    Q0 = np.concatenate(starts)
    d = np.atleast_2d(robot.forward_kinematics(Q0[:1])).shape[1]
    if p.shape != (d,):
        raise ProblemError(f"{name}: expected shape ({d},) for this robot's tool, got {p.shape}")
    target = _Target(robot, p, R, as_positive_float("rotation_weight", rotation_weight))
    Q, ep, eo = _solve_lm(target, Q0, tol, int(max_iter))
    converged = (ep <= tol) & (eo <= tol)
    Qw, inside = wrap_into_limits(Q, robot, ref)
    good = converged & inside
    if not good.any():
        best = int(np.argmin(ep + eo))
        what = "position" if R is None else "pose"
        if converged.any():
            reason = (f"{int(converged.sum())} seeds reached it, but no solution is within the "
                      "joint limits")
        else:
            reason = (f"no {what} solution from {Q0.shape[0]} seeds (closest approach: "
                      f"position error {ep[best]:.3g} m"
                      + ("" if R is None else f", orientation error {eo[best]:.3g} rad") + ")")
        raise ProblemError(f"{name} = {p.tolist()} is unreachable: {reason}")
    sols = Qw[good]
    as_choice("redundancy", redundancy, ("closest", "sample"))
    count = as_int("self_motion", self_motion, minimum=0)
    step = as_positive_float("self_motion_step", self_motion_step)
    posture = ref
    if redundancy == "closest" and robot.n_dof > (d if R is None else 6):
        posture = ref if ref is not None else posture_reference(robot)
        sols = closest_on_self_motion(target, robot, sols, posture, tol)
        if count:
            sols = np.concatenate([sols, self_motion_samples(target, robot, sols, count, step,
                                                             tol)])
    kept: list[np.ndarray] = []
    for q in sols:
        if all(np.max(np.abs(q - k)) >= distinct for k in kept):
            kept.append(q)
    out = np.array(kept)
    if posture is not None:
        out = out[np.argsort(np.linalg.norm(out - posture, axis=1), kind="stable")]
    return out


def posture_reference(robot: Robot) -> np.ndarray:
    """The middle of each joint's limits (rad / m); 0 where a side is unbounded."""
    lo, hi, _ = _limits(robot)
    both = np.isfinite(lo) & np.isfinite(hi)
    return np.where(both, 0.5 * (np.where(both, lo, 0) + np.where(both, hi, 0)), 0.0)


def _inside(robot: Robot, Q) -> np.ndarray:
    lo, hi, _ = _limits(robot)
    return ((Q >= lo - 1e-12) & (Q <= hi + 1e-12)).all(axis=1)


def _task_step(target: _Target, Q):
    """Gauss-Newton correction ``-J^+ e`` and the null-space basis of J, per row."""
    e, ep, eo = target.residual(Q)
    J = target.jacobian(Q)
    U, sv, Vt = np.linalg.svd(J)  # J (S, m, n): U (S, m, m), Vt (S, n, n)
    r = J.shape[1]
    inv = np.where(sv > 1e-9 * sv[:, :1], 1.0 / np.where(sv > 0, sv, 1.0), 0.0)
    corr = -np.einsum("sji,sj,skj,sk->si", Vt[:, :r, :], inv, U, e)
    return corr, Vt[:, r:, :], ep, eo


def closest_on_self_motion(target: _Target, robot: Robot, Q, posture, tol: float,
                           max_iter: int = 200) -> np.ndarray:
    """Each row of ``Q`` (solutions of one target) moved along its self-motion to a local
    minimum of ``|q - posture|^2`` that still reaches the target, within the joint limits.

    Projected Gauss-Newton: ``dq = -J^+ e - N (q - posture)`` with ``N`` the projector on the
    null space of the task Jacobian; steps are shortened (halved) to stay within the limits
    and capped at 0.3 rad. A row that cannot be moved keeps its value.
    """
    Q = np.array(Q, dtype=float)
    active = np.ones(Q.shape[0], dtype=bool)
    for _ in range(int(max_iter)):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        corr, null, ep, eo = _task_step(target, Q[idx])
        g = Q[idx] - posture
        ng = np.einsum("ski,skj,sj->si", null, null, g)
        step = corr - ng
        size = np.linalg.norm(step, axis=1)
        step *= np.minimum(1.0, 0.3 / np.maximum(size, 1e-300))[:, None]
        done = (np.linalg.norm(ng, axis=1) < 1e-10) & (ep <= tol) & (eo <= tol)
        scale = np.ones(idx.size)
        for _ in range(12):  # shorten steps that leave the joint limits
            ok = _inside(robot, Q[idx] + scale[:, None] * step)
            if ok.all():
                break
            scale = np.where(ok, scale, 0.5 * scale)
        ok = _inside(robot, Q[idx] + scale[:, None] * step)
        Q[idx[ok]] += scale[ok, None] * step[ok]
        active[idx[done | ~ok]] = False
    # reach the target to tol again (the last steps may leave ~1e-12 behind)
    for _ in range(20):
        corr, _, ep, eo = _task_step(target, Q)
        if np.all((ep <= tol) & (eo <= tol)):
            break
        Q = Q + corr
    return Q[_converged(target, Q, tol) & _inside(robot, Q)]


def _converged(target: _Target, Q, tol: float) -> np.ndarray:
    _, ep, eo = target.residual(Q)
    return (ep <= tol) & (eo <= tol)


def self_motion_samples(target: _Target, robot: Robot, Q, count: int, step: float,
                        tol: float) -> np.ndarray:
    """``count`` configurations per row of ``Q`` along the self-motion through it: steps of
    ``step`` rad along the first null-space direction (sign fixed by its largest component),
    each projected back onto the target, alternately on the + and - side."""
    out = []
    for q0 in np.asarray(Q, dtype=float):
        sides = {}
        for sign in (1.0, -1.0):
            q, d_prev, pts = q0.copy(), None, []
            for _ in range((count + 1) // 2 if sign > 0 else count // 2):
                _, null, _, _ = _task_step(target, q[None, :])
                d = null[0, 0]
                if d_prev is None:
                    d = d * np.sign(d[np.argmax(np.abs(d))]) * sign
                elif d @ d_prev < 0:
                    d = -d
                qn = q + step * d
                for _ in range(20):
                    corr, _, ep, eo = _task_step(target, qn[None, :])
                    if ep[0] <= tol and eo[0] <= tol:
                        break
                    qn = qn + corr[0]
                if not (_converged(target, qn[None], tol)[0] and _inside(robot, qn[None])[0]):
                    break
                pts.append(qn)
                q, d_prev = qn, d
            sides[sign] = pts
        for i in range(max(len(sides[1.0]), len(sides[-1.0]))):
            out += [p[i] for p in (sides[1.0], sides[-1.0]) if i < len(p)]
    n = np.asarray(Q).shape[1]
    return np.array(out).reshape(-1, n)


def task_configurations(robot: Robot, positions, orientations=None, *, reference=None,
                        rng: np.random.Generator | None = None, **options) -> list[np.ndarray]:
    """The IK solutions of every task point: a list of arrays ``(k_i, n)``.

    Parameters
    ----------
    robot : Robot
    positions : array (n_c, d)
        Tool positions (m).
    orientations : array (3, 3) or (n_c, 3, 3), optional
        One tool orientation for all points, or one per point.
    reference : array (n,), optional
        Reference posture; each point's solutions are sorted closest first.
    rng : numpy.random.Generator, optional
        Shared by all points (default ``numpy.random.default_rng(0)``).
    **options
        Passed to :func:`inverse_kinematics`.

    Raises
    ------
    ProblemError
        Naming the first unreachable point, ``positions[i]``.
    """
    P = as_float_array("positions", positions, ndim=2)
    if orientations is None:
        Rs = [None] * P.shape[0]
    else:
        Ra = as_float_array("orientations", orientations)
        if Ra.shape == (3, 3):
            Rs = [Ra] * P.shape[0]
        elif Ra.shape == (P.shape[0], 3, 3):
            Rs = list(Ra)
        else:
            raise ProblemError(f"orientations: expected shape (3, 3) or ({P.shape[0]}, 3, 3), "
                               f"got {Ra.shape}")
    rng = np.random.default_rng(0) if rng is None else rng
    return [inverse_kinematics(robot, p, R, reference=reference, rng=rng,
                               name=f"positions[{i}]", **options)
            for i, (p, R) in enumerate(zip(P, Rs, strict=True))]


def select_configurations(configurations, reference=None) -> np.ndarray:
    """One configuration per point: the one closest to ``reference`` (Euclidean, rad / m).

    Parameters
    ----------
    configurations : list of arrays (k_i, n)
        As returned by :func:`task_configurations`.
    reference : array (n,), optional
        Default: the first row of each point's array (the closest to the reference the IK was
        given, if any).

    Returns
    -------
    array (n_c, n)
        Joint-space points for :class:`~toptour.TraversalProblem`.
    """
    rows = []
    for i, C in enumerate(configurations):
        C = as_float_array(f"configurations[{i}]", C, ndim=2)
        if C.shape[0] == 0:
            raise ProblemError(f"configurations[{i}]: no configuration")
        if reference is None:
            rows.append(C[0])
        else:
            ref = as_float_array("reference", reference, shape=(C.shape[1],))
            rows.append(C[np.argmin(np.linalg.norm(C - ref, axis=1))])
    return np.array(rows)


def shifted_configurations(q, lower, upper, revolute=None) -> np.ndarray:
    """Every configuration ``q + 2 pi k`` (k integer per revolute joint) within the limits.

    Parameters
    ----------
    q : array (n,)
        A joint configuration (rad).
    lower, upper : arrays (n,)
        Joint position limits (rad); must be finite for revolute joints.
    revolute : bool array (n,), optional
        Joints whose angle may be shifted by 2 pi (default all).

    Returns
    -------
    array (k, n)
        The configurations, ``q`` itself first if it is within the limits.
    """
    q = as_float_array("q", q, ndim=1)
    n = q.size
    lo = as_float_array("lower", lower, shape=(n,), allow_inf=True)
    hi = as_float_array("upper", upper, shape=(n,), allow_inf=True)
    rev = np.ones(n, bool) if revolute is None else np.asarray(revolute, bool)
    if rev.shape != (n,):
        raise ProblemError(f"revolute: expected shape ({n},), got {rev.shape}")
    choices = []
    for j in range(n):
        if not rev[j]:
            choices.append([q[j]] if lo[j] <= q[j] <= hi[j] else [])
            continue
        if not (np.isfinite(lo[j]) and np.isfinite(hi[j])):
            raise ProblemError(f"lower/upper[{j}]: finite limits are needed to shift a "
                               f"revolute joint by 2 pi, got [{lo[j]}, {hi[j]}]")
        k0 = int(np.ceil((lo[j] - q[j]) / (2 * np.pi) - 1e-12))
        k1 = int(np.floor((hi[j] - q[j]) / (2 * np.pi) + 1e-12))
        ks = sorted(range(k0, k1 + 1), key=lambda k: (abs(k), k))  # 0 first
        choices.append([q[j] + 2 * np.pi * k for k in ks])
    rows = list(itertools.product(*choices))
    return np.asarray(rows, dtype=float).reshape(len(rows), n)


def planar_configurations(robot, task_points, elbows=(+1, -1), lower=None,
                          upper=None) -> list[np.ndarray]:
    """Joint configurations of each Cartesian point for a :class:`~toptour.PlanarTwoLink`.

    Every IK branch in ``elbows`` and, with finite ``lower``/``upper`` (rad, shape (2,)), every
    2 pi shift within those limits. Returns one array (k_i, 2) per point, the first branch's
    unshifted solution first.
    """
    task = as_float_array("task_points", task_points, ndim=2)
    sols = [robot.ik_branch(task, elbow=e) for e in elbows]
    out = []
    for i in range(task.shape[0]):
        rows = []
        for s in sols:
            if lower is None and upper is None:
                rows.append(s[i][None, :])
            else:
                rows.append(shifted_configurations(s[i], lower, upper))
        C = np.concatenate(rows, axis=0)
        _, keep = np.unique(np.round(C, 12), axis=0, return_index=True)
        out.append(C[np.sort(keep)])
    return out
