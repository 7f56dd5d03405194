"""Symbolic (CasADi) inverse dynamics and tool kinematics of toptour's robots.

The free-path optimal control problem needs the robot's dynamics as expressions that CasADi can
differentiate twice (IPOPT with exact Hessians). :func:`symbolic_robot` builds them:

* :class:`~toptour.model.PlanarTwoLink`: the closed form of ``model/planar.py``, both the
  ``"textbook"`` and the paper-as-printed (``"paper"``) model;
* :class:`~toptour.model.UrdfRobot`: the recursive Newton-Euler algorithm written out from the
  pinocchio model's data (joint placements, joint axes, ``model.inertias``, ``model.gravity``),
  because the PyPI ``pin`` build has no ``pinocchio.casadi``; the tool position follows the
  kinematic chain to the tool frame;
* any other robot type registered with :func:`register_symbolic`.

Tests check every expression against the robot's own numeric ``inverse_dynamics``,
``forward_kinematics`` and ``jacobian`` at random states.

Units: SI (rad, rad/s, rad/s^2, m, N·m).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ProblemError, SolverError
from ..model.planar import PlanarTwoLink


def casadi_module():
    """Import CasADi, or raise :class:`~toptour.errors.SolverError` saying how to get it."""
    try:
        import casadi
    except ImportError as exc:
        raise SolverError(
            "the free-path OCP reference needs CasADi (with its bundled IPOPT), which is not "
            "installed: pip install 'casadi>=3.6' (or the extra: pip install 'toptour[ocp]') "
            f"({exc})") from None
    return casadi


@dataclass(frozen=True)
class SymbolicRobot:
    """CasADi functions of one robot.

    Attributes
    ----------
    n_dof : int
        Number of joints n.
    inverse_dynamics : casadi.Function
        ``(q (n,), qd (n,), qdd (n,)) -> tau (n,)`` in N·m.
    tool_position : casadi.Function
        ``q (n,) -> p (d,)`` in m (d = 2 for the planar arm, 3 for a URDF robot).
    tool_velocity : casadi.Function
        ``(q (n,), qd (n,)) -> J(q) qd (d,)`` in m/s.
    """

    n_dof: int
    inverse_dynamics: object
    tool_position: object
    tool_velocity: object


def _finish(ca, n: int, tau_expr, p_expr, q, qd, qdd) -> SymbolicRobot:
    tau = ca.Function("inverse_dynamics", [q, qd, qdd], [tau_expr], ["q", "qd", "qdd"], ["tau"])
    pos = ca.Function("tool_position", [q], [p_expr], ["q"], ["p"])
    vel = ca.Function("tool_velocity", [q, qd], [ca.jtimes(p_expr, q, qd)], ["q", "qd"], ["v"])
    return SymbolicRobot(n_dof=n, inverse_dynamics=tau, tool_position=pos, tool_velocity=vel)


def planar_two_link(robot) -> SymbolicRobot:
    """The two-link arm's closed form (both models of :class:`~toptour.model.PlanarTwoLink`)."""
    ca = casadi_module()
    q, qd, qdd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2), ca.SX.sym("qdd", 2)
    l1, l2, m1, m2, g = robot.l1, robot.l2, robot.m1, robot.m2, robot.g
    c2 = ca.cos(q[1])
    c12 = ca.cos(q[0] + q[1])
    m11 = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2
    m12 = m2 * l2**2 + m2 * l1 * l2 * c2
    m22 = m2 * l2**2
    h = m2 * l1 * l2 * ca.sin(q[1])
    v1, v2 = qd[0], qd[1]
    if robot.model == "textbook":
        cor1 = -h * (2 * v1 * v2 + v2**2)
        cor2 = h * v1**2
        grav1 = g * ((m1 + m2) * l1 * ca.cos(q[0]) + m2 * l2 * c12)
    else:  # the paper as printed (see PlanarTwoLink)
        cor1 = -h * v1**2 - 2 * h * v1 * v2
        cor2 = h * v2**2
        grav1 = g * ((m1 + m2) * l1 * c2 + m2 * l2 * c12)
    grav2 = g * m2 * l2 * c12
    tau = ca.vertcat(m11 * qdd[0] + m12 * qdd[1] + cor1 + grav1,
                     m12 * qdd[0] + m22 * qdd[1] + cor2 + grav2)
    p = ca.vertcat(l1 * ca.cos(q[0]) + l2 * c12, l1 * ca.sin(q[0]) + l2 * ca.sin(q[0] + q[1]))
    return _finish(ca, 2, tau, p, q, qd, qdd)


def _rot(ca, axis: np.ndarray, angle):
    """Rotation matrix (3 x 3 SX) by ``angle`` about the unit ``axis`` (Rodrigues)."""
    K = ca.DM([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def _urdf_joints(model):
    """Per pinocchio joint j >= 1: kind "R"/"P", unit axis (3,) in the joint frame, velocity
    index; 1-DoF joints only (the joints :class:`~toptour.model.UrdfRobot` accepts)."""
    out = [None]
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nv != 1 or joint.nq not in (1, 2):
            raise ProblemError(
                f"robot: joint {model.names[j]!r} ({joint.shortname()}) is not a 1-DoF joint")
        jdata = joint.createData()
        joint.calc(jdata, np.array([0.0]) if joint.nq == 1 else np.array([1.0, 0.0]))
        S = np.asarray(jdata.S, dtype=float).ravel()  # (linear, angular)
        lin, ang = S[:3], S[3:]
        if np.linalg.norm(lin) < 1e-12:
            out.append(("R", ang / np.linalg.norm(ang), int(joint.idx_v)))
        elif np.linalg.norm(ang) < 1e-12:
            out.append(("P", lin / np.linalg.norm(lin), int(joint.idx_v)))
        else:
            raise ProblemError(
                f"robot: joint {model.names[j]!r} is neither revolute nor prismatic")
    return out


def urdf_rnea(robot) -> SymbolicRobot:
    """RNEA of a :class:`~toptour.model.UrdfRobot`, written from its pinocchio model.

    Conventions as pinocchio's: each body's quantities in its joint frame; the base
    acceleration is ``-model.gravity``; ``liMi = jointPlacement * joint motion``; the spatial
    inertia of joint j's subtree body is ``model.inertias[j]`` (mass, centre of mass ``lever``,
    rotational inertia about the centre of mass). Forward pass::

        v_j = X_j^-1 v_parent + S_j qd_j,   a_j = X_j^-1 a_parent + S_j qdd_j + v_j x S_j qd_j
        f_j = I_j a_j + v_j x* I_j v_j

    backward pass ``tau_j = S_j . f_j``, ``f_parent += X_j f_j``.
    """
    ca = casadi_module()
    model = robot.model
    n = int(model.nv)
    joints = _urdf_joints(model)
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    nj = model.njoints
    parents = [int(p) for p in model.parents]
    R = [None] * nj  # rotation of frame j in its parent
    p = [None] * nj  # origin of frame j in its parent's axes
    w = [ca.SX.zeros(3)] * nj  # angular velocity (frame j axes)
    v = [ca.SX.zeros(3)] * nj  # linear velocity of frame j's origin
    dw = [ca.SX.zeros(3)] * nj
    dv = [ca.SX.zeros(3)] * nj
    dv[0] = ca.DM(-np.asarray(model.gravity.linear, dtype=float))
    dw[0] = ca.DM(-np.asarray(model.gravity.angular, dtype=float))
    f = [None] * nj  # force (linear), moment about frame origin (both frame j axes)
    m_ = [None] * nj
    for j in range(1, nj):
        kind, axis, iv = joints[j]
        Rp = ca.DM(np.asarray(model.jointPlacements[j].rotation, dtype=float))
        pp = ca.DM(np.asarray(model.jointPlacements[j].translation, dtype=float))
        ax = ca.DM(axis)
        if kind == "R":
            R[j], p[j] = Rp @ _rot(ca, axis, q[iv]), pp
        else:
            R[j], p[j] = Rp, pp + Rp @ ax * q[iv]
        lam = parents[j]
        Rt = R[j].T
        # parent motion seen in frame j (spatial transform X_j^-1)
        w_in = Rt @ w[lam]
        v_in = Rt @ (v[lam] + ca.cross(w[lam], p[j]))
        dw_in = Rt @ dw[lam]
        dv_in = Rt @ (dv[lam] + ca.cross(dw[lam], p[j]))
        if kind == "R":
            s_w, s_v = ax, ca.DM.zeros(3)
        else:
            s_w, s_v = ca.DM.zeros(3), ax
        w[j] = w_in + s_w * qd[iv]
        v[j] = v_in + s_v * qd[iv]
        # a_j = X a_parent + S qdd + v_j x (S qd)
        dw[j] = dw_in + s_w * qdd[iv] + ca.cross(w[j], s_w * qd[iv])
        dv[j] = (dv_in + s_v * qdd[iv] + ca.cross(w[j], s_v * qd[iv])
                 + ca.cross(v[j], s_w * qd[iv]))
        inertia = model.inertias[j]
        mass = float(inertia.mass)
        c = ca.DM(np.asarray(inertia.lever, dtype=float))
        Ic = ca.DM(np.asarray(inertia.inertia, dtype=float))

        def momentum(om, vl, mass=mass, c=c, Ic=Ic):
            """Spatial inertia times motion: (linear h, angular L about the frame origin)."""
            h = mass * (vl + ca.cross(om, c))
            return h, Ic @ om + ca.cross(c, h)

        h_a, L_a = momentum(dw[j], dv[j])
        h_v, L_v = momentum(w[j], v[j])
        f[j] = h_a + ca.cross(w[j], h_v)
        m_[j] = L_a + ca.cross(w[j], L_v) + ca.cross(v[j], h_v)
    tau = [None] * n
    for j in range(nj - 1, 0, -1):
        kind, axis, iv = joints[j]
        ax = ca.DM(axis)
        tau[iv] = ca.dot(ax, m_[j]) if kind == "R" else ca.dot(ax, f[j])
        lam = parents[j]
        if lam > 0:
            fp = R[j] @ f[j]
            f[lam] = f[lam] + fp
            m_[lam] = m_[lam] + R[j] @ m_[j] + ca.cross(p[j], fp)
    # tool position: world pose of the tool frame's parent joint, then the frame placement
    frame = model.frames[robot.tool_frame_id]
    chain = [int(j) for j in model.supports[int(frame.parentJoint)] if j > 0]
    Rw, pw = ca.DM.eye(3), ca.DM.zeros(3)
    for j in chain:
        pw = pw + Rw @ p[j]
        Rw = Rw @ R[j]
    p_tool = pw + Rw @ ca.DM(np.asarray(frame.placement.translation, dtype=float))
    return _finish(ca, n, ca.vertcat(*tau), p_tool, q, qd, qdd)


_BUILDERS: dict[type, Callable] = {}


def register_symbolic(robot_type: type, builder: Callable) -> None:
    """Register ``builder(robot) -> SymbolicRobot`` for robots of ``robot_type``."""
    _BUILDERS[robot_type] = builder


def symbolic_robot(robot) -> SymbolicRobot:
    """The :class:`SymbolicRobot` of ``robot`` (planar two-link arm, URDF robot, or a
    registered type).

    Raises
    ------
    SolverError
        CasADi is missing.
    ProblemError
        No symbolic model is known for the robot's type.
    """
    casadi_module()
    for cls in type(robot).__mro__:
        if cls in _BUILDERS:
            return _BUILDERS[cls](robot)
    if isinstance(robot, PlanarTwoLink):
        return planar_two_link(robot)
    if hasattr(robot, "model") and hasattr(robot, "tool_frame_id"):  # a UrdfRobot
        return urdf_rnea(robot)
    raise ProblemError(
        f"robot: no symbolic (CasADi) dynamics for {type(robot).__name__}; known are "
        "PlanarTwoLink and UrdfRobot, others can be added with "
        "toptour.reference.register_symbolic")
