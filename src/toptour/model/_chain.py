"""Compiled forward kinematics of a serial chain: the tool Jacobian at many configurations.

:meth:`toptour.model.urdf.UrdfRobot.tool_jacobian` in numpy multiplies stacks of 3 x 3
matrices joint by joint (``(K, 3, 3) @ (3, 3)``, Rodrigues' formula on (K,) angles), and at a
few hundred points that is numpy's per-call overhead, not arithmetic: about 0.7 ms per call on
the six-axis arm, a quarter of an order's evaluation. Here one compiled loop runs over the
points and the joints (numba, on-disk cache); without numba the numpy code is used.
"""

from __future__ import annotations

import math

import numpy as np

from .._util import HAVE_NUMBA, njit  # noqa: F401 - HAVE_NUMBA re-exported


@njit(cache=True, inline="always")
def _joint_rotation(place_R, i, axis, x, out):
    """``out = place_R[i] @ G``, G the rotation by ``x`` (rad) about ``axis[i]``: Rodrigues'
    formula, or its two-column form when the axis is a coordinate axis (``+-e_x``, ``+-e_y``,
    ``+-e_z``, as in most URDFs)."""
    ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
    s, c = math.sin(x), math.cos(x)
    if ux == 0.0 and uy == 0.0 and abs(uz) == 1.0:
        ss = s * uz
        for a in range(3):
            p0, p1 = place_R[i, a, 0], place_R[i, a, 1]
            out[a, 0] = p0 * c + p1 * ss
            out[a, 1] = p1 * c - p0 * ss
            out[a, 2] = place_R[i, a, 2]
    elif ux == 0.0 and uz == 0.0 and abs(uy) == 1.0:
        ss = s * uy
        for a in range(3):
            p0, p2 = place_R[i, a, 0], place_R[i, a, 2]
            out[a, 0] = p0 * c - p2 * ss
            out[a, 1] = place_R[i, a, 1]
            out[a, 2] = p2 * c + p0 * ss
    elif uy == 0.0 and uz == 0.0 and abs(ux) == 1.0:
        ss = s * ux
        for a in range(3):
            p1, p2 = place_R[i, a, 1], place_R[i, a, 2]
            out[a, 0] = place_R[i, a, 0]
            out[a, 1] = p1 * c + p2 * ss
            out[a, 2] = p2 * c - p1 * ss
    else:
        t = 1.0 - c
        g00 = 1.0 + t * (-(uy * uy) - uz * uz)
        g01 = -s * uz + t * (ux * uy)
        g02 = s * uy + t * (ux * uz)
        g10 = s * uz + t * (ux * uy)
        g11 = 1.0 + t * (-(ux * ux) - uz * uz)
        g12 = -s * ux + t * (uy * uz)
        g20 = -s * uy + t * (ux * uz)
        g21 = s * ux + t * (uy * uz)
        g22 = 1.0 + t * (-(ux * ux) - uy * uy)
        for a in range(3):
            r0, r1, r2 = place_R[i, a, 0], place_R[i, a, 1], place_R[i, a, 2]
            out[a, 0] = r0 * g00 + r1 * g10 + r2 * g20
            out[a, 1] = r0 * g01 + r1 * g11 + r2 * g21
            out[a, 2] = r0 * g02 + r1 * g12 + r2 * g22


@njit(cache=True, inline="always")
def _chain_frames(q, k, idx_v, revolute, axis, place_R, place_p, tool_p, R, Rn, G, p, w, pj):
    """Forward kinematics of configuration ``q[k]``: each chain joint's axis ``w[i]`` and
    origin ``pj[i]`` in the base frame (after its own motion), and the tool point (returned).
    ``R``, ``Rn``, ``G`` (3, 3) and ``p`` (3,) are work space."""
    m = idx_v.size
    for a in range(3):
        p[a] = 0.0
        for b in range(3):
            R[a, b] = 1.0 if a == b else 0.0
    for i in range(m):
        # placement and motion: p += R place_p, R = R (place_R G(q)) (or R place_R, and
        # p += R axis q for a prismatic joint)
        for a in range(3):
            p[a] += R[a, 0] * place_p[i, 0] + R[a, 1] * place_p[i, 1] + R[a, 2] * place_p[i, 2]
        x = q[k, idx_v[i]]
        if revolute[i]:
            _joint_rotation(place_R, i, axis, x, G)
        else:
            for a in range(3):
                for b in range(3):
                    G[a, b] = place_R[i, a, b]
        for a in range(3):
            for b in range(3):
                Rn[a, b] = R[a, 0] * G[0, b] + R[a, 1] * G[1, b] + R[a, 2] * G[2, b]
        for a in range(3):
            for b in range(3):
                R[a, b] = Rn[a, b]
        ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
        if not revolute[i]:
            for a in range(3):
                p[a] += (R[a, 0] * ux + R[a, 1] * uy + R[a, 2] * uz) * x
        for a in range(3):
            w[i, a] = R[a, 0] * ux + R[a, 1] * uy + R[a, 2] * uz
            pj[i, a] = p[a]
    t0 = p[0] + R[0, 0] * tool_p[0] + R[0, 1] * tool_p[1] + R[0, 2] * tool_p[2]
    t1 = p[1] + R[1, 0] * tool_p[0] + R[1, 1] * tool_p[1] + R[1, 2] * tool_p[2]
    t2 = p[2] + R[2, 0] * tool_p[0] + R[2, 1] * tool_p[1] + R[2, 2] * tool_p[2]
    return t0, t1, t2


@njit(cache=True, inline="always")
def _frames_work(m):
    """Work space of :func:`_chain_frames` for a chain of ``m`` joints."""
    return (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3),
            np.empty((m, 3)), np.empty((m, 3)))


@njit(cache=True, inline="always")
def _linear_column(revolute, w, pj, i, t0, t1, t2):
    """Joint ``i``'s column of the tool point's linear Jacobian: ``w x (tool - origin)`` for a
    revolute joint, ``w`` for a prismatic one (base frame, from :func:`_chain_frames`)."""
    if revolute[i]:
        d0, d1, d2 = t0 - pj[i, 0], t1 - pj[i, 1], t2 - pj[i, 2]
        return (w[i, 1] * d2 - w[i, 2] * d1, w[i, 2] * d0 - w[i, 0] * d2,
                w[i, 0] * d1 - w[i, 1] * d0)
    return w[i, 0], w[i, 1], w[i, 2]


@njit(cache=True)
def chain_jacobian(q, idx_v, revolute, axis, place_R, place_p, tool_p, n, J):
    """Fill ``J`` (K, 6, n) with the tool Jacobian of a serial chain at configurations ``q``.

    Chain joint ``i`` (base to tool) moves ``q[:, idx_v[i]]`` (rad or m) about or along
    ``axis[i]`` (3,) in its own frame, placed by ``place_R[i]`` (3, 3), ``place_p[i]`` (3,)
    in the frame of joint ``i - 1`` (the base for ``i = 0``); the tool point sits at
    ``tool_p`` (3,) in the last joint's frame. Rows 0-2: the tool point's linear velocity per
    joint speed, rows 3-5: the angular velocity, in base-frame axes. Columns not on the chain
    are left as they are (zeros).
    """
    m = idx_v.size
    R, Rn, G, p, w, pj = _frames_work(m)
    for k in range(q.shape[0]):
        t0, t1, t2 = _chain_frames(q, k, idx_v, revolute, axis, place_R, place_p, tool_p, R,
                                   Rn, G, p, w, pj)
        for i in range(m):
            col = idx_v[i]
            J[k, 0, col], J[k, 1, col], J[k, 2, col] = _linear_column(revolute, w, pj, i, t0,
                                                                      t1, t2)
            if revolute[i]:
                J[k, 3, col] = w[i, 0]
                J[k, 4, col] = w[i, 1]
                J[k, 5, col] = w[i, 2]


@njit(cache=True)
def chain_tool_velocity(q, qd, idx_v, revolute, axis, place_R, place_p, tool_p, v):
    """Fill ``v`` (K, 3) with the tool point's linear velocity ``J(q) qd`` (m/s, base frame)
    at configurations ``q`` and joint speeds ``qd`` (K, n): :func:`chain_jacobian`'s first
    three rows times ``qd``, without forming J."""
    m = idx_v.size
    R, Rn, G, p, w, pj = _frames_work(m)
    for k in range(q.shape[0]):
        t0, t1, t2 = _chain_frames(q, k, idx_v, revolute, axis, place_R, place_p, tool_p, R,
                                   Rn, G, p, w, pj)
        v0 = v1 = v2 = 0.0
        for i in range(m):
            x = qd[k, idx_v[i]]
            j0, j1, j2 = _linear_column(revolute, w, pj, i, t0, t1, t2)
            v0 += j0 * x
            v1 += j1 * x
            v2 += j2 * x
        v[k, 0] = v0
        v[k, 1] = v1
        v[k, 2] = v2


@njit(cache=True, inline="always")
def _to_child(R, p, i, ml, ma):
    """Row ``i + 1`` of a motion (``ml`` linear, ``ma`` angular, (n + 1, 3), row 0 the base)
    from row ``i``: the parent's motion seen at joint ``i``'s origin (``R[i]``, ``p[i]``: its
    frame in the parent's): ``ang' = R^T ang``, ``lin' = R^T (lin + ang x p)``."""
    a0, a1, a2 = ma[i, 0], ma[i, 1], ma[i, 2]
    x0 = ml[i, 0] + a1 * p[i, 2] - a2 * p[i, 1]
    x1 = ml[i, 1] + a2 * p[i, 0] - a0 * p[i, 2]
    x2 = ml[i, 2] + a0 * p[i, 1] - a1 * p[i, 0]
    for a in range(3):
        ml[i + 1, a] = R[i, 0, a] * x0 + R[i, 1, a] * x1 + R[i, 2, a] * x2
        ma[i + 1, a] = R[i, 0, a] * a0 + R[i, 1, a] * a1 + R[i, 2, a] * a2


@njit(cache=True, inline="always")
def _add_cross(dst, src, j, w0, w1, w2):
    """``dst[j] += src[j] x w``."""
    s0, s1, s2 = src[j, 0], src[j, 1], src[j, 2]
    dst[j, 0] += s1 * w2 - s2 * w1
    dst[j, 1] += s2 * w0 - s0 * w2
    dst[j, 2] += s0 * w1 - s1 * w0


@njit(cache=True, inline="always")
def _to_parent(R, p, i, fl, fa):
    """Add body ``i``'s force (row ``i + 1`` of ``fl``, ``fa`` (n + 1, 3)) to its parent's
    (row ``i``): ``fl += R fl_i``, ``fa += R fa_i + p x (R fl_i)``."""
    j = i + 1
    t0 = R[i, 0, 0] * fl[j, 0] + R[i, 0, 1] * fl[j, 1] + R[i, 0, 2] * fl[j, 2]
    t1 = R[i, 1, 0] * fl[j, 0] + R[i, 1, 1] * fl[j, 1] + R[i, 1, 2] * fl[j, 2]
    t2 = R[i, 2, 0] * fl[j, 0] + R[i, 2, 1] * fl[j, 1] + R[i, 2, 2] * fl[j, 2]
    n0 = R[i, 0, 0] * fa[j, 0] + R[i, 0, 1] * fa[j, 1] + R[i, 0, 2] * fa[j, 2]
    n1 = R[i, 1, 0] * fa[j, 0] + R[i, 1, 1] * fa[j, 1] + R[i, 1, 2] * fa[j, 2]
    n2 = R[i, 2, 0] * fa[j, 0] + R[i, 2, 1] * fa[j, 1] + R[i, 2, 2] * fa[j, 2]
    fl[i, 0] += t0
    fl[i, 1] += t1
    fl[i, 2] += t2
    fa[i, 0] += n0 + p[i, 1] * t2 - p[i, 2] * t1
    fa[i, 1] += n1 + p[i, 2] * t0 - p[i, 0] * t2
    fa[i, 2] += n2 + p[i, 0] * t1 - p[i, 1] * t0


@njit(cache=True, inline="always")
def _inertia_times(mass, com, Ic, i, ml, ma, fl, fa):
    """Row ``i + 1``: body ``i``'s spatial inertia (mass, centre of mass ``com[i]``,
    rotational inertia ``Ic[i]`` about it) times the motion in row ``i + 1`` of ``ml``, ``ma``:
    ``f_lin = m (lin - com x ang)``, ``f_ang = Ic ang + com x f_lin``."""
    j = i + 1
    c0, c1, c2 = com[i, 0], com[i, 1], com[i, 2]
    a0, a1, a2 = ma[j, 0], ma[j, 1], ma[j, 2]
    m = mass[i]
    f0 = m * (ml[j, 0] - (c1 * a2 - c2 * a1))
    f1 = m * (ml[j, 1] - (c2 * a0 - c0 * a2))
    f2 = m * (ml[j, 2] - (c0 * a1 - c1 * a0))
    fl[j, 0], fl[j, 1], fl[j, 2] = f0, f1, f2
    fa[j, 0] = Ic[i, 0, 0] * a0 + Ic[i, 0, 1] * a1 + Ic[i, 0, 2] * a2 + (c1 * f2 - c2 * f1)
    fa[j, 1] = Ic[i, 1, 0] * a0 + Ic[i, 1, 1] * a1 + Ic[i, 1, 2] * a2 + (c2 * f0 - c0 * f2)
    fa[j, 2] = Ic[i, 2, 0] * a0 + Ic[i, 2, 1] * a1 + Ic[i, 2, 2] * a2 + (c0 * f1 - c1 * f0)


@njit(cache=True)
def chain_path_dynamics(q, dq, ddq, revolute, axis, place_R, place_p, mass, com, inertia,
                        armature, gravity, m_out, c_out, g_out):
    """``m, c, g`` of ``tau = m b + c a + g`` along a path (N·m), for a serial chain whose
    joint ``i`` moves coordinate ``i`` (every joint of the model, base to tip).

    At each of the K configurations ``q`` (K, n) with path derivatives ``dq = q'``, ``ddq =
    q''`` (K, n), the recursive Newton-Euler algorithm (spatial vectors in each joint's frame,
    pinocchio's conventions) runs three passes on shared kinematics: ``g`` (gravity alone),
    ``m = M(q) q'`` (unit joint accelerations q', no velocity) and ``c = M(q) q'' + C(q, q')
    q'`` (velocities q', accelerations q'', no gravity); ``armature`` (n,) adds its rotor
    inertia times the joint accelerations, as pinocchio's RNEA does. Joint ``i``: axis
    ``axis[i]`` (3,) in its frame, placed by ``place_R[i]``, ``place_p[i]`` in the previous
    joint's frame; its body's ``mass[i]`` (kg), centre of mass ``com[i]`` (m) and rotational
    inertia about it ``inertia[i]`` (kg·m^2), in its frame; ``gravity`` (3,) m/s^2 in the
    base frame. Outputs (K, n), filled.
    """
    K, n = q.shape
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    G = np.empty((3, 3))
    # motions and forces of the three passes, row i + 1 for body i, row 0 the base
    ag_l, ag_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    am_l, am_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    ac_l, ac_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    v_l, v_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    fg_l, fg_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    fm_l, fm_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    fc_l, fc_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    h_l, h_a = np.zeros((n + 1, 3)), np.zeros((n + 1, 3))
    for a in range(3):
        ag_l[0, a] = -gravity[a]  # the base accelerates up: gravity on every body
    for k in range(K):
        for i in range(n):
            x = q[k, i]
            ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
            if revolute[i]:
                _joint_rotation(place_R, i, axis, x, G)
                for a in range(3):
                    p[i, a] = place_p[i, a]
                    for b in range(3):
                        R[i, a, b] = G[a, b]
            else:
                for a in range(3):
                    p[i, a] = place_p[i, a] + (place_R[i, a, 0] * ux + place_R[i, a, 1] * uy
                                               + place_R[i, a, 2] * uz) * x
                    for b in range(3):
                        R[i, a, b] = place_R[i, a, b]
            _to_child(R, p, i, ag_l, ag_a)
            _to_child(R, p, i, am_l, am_a)
            _to_child(R, p, i, ac_l, ac_a)
            _to_child(R, p, i, v_l, v_a)
            j = i + 1
            qd, qdd = dq[k, i], ddq[k, i]
            w0, w1, w2 = ux * qd, uy * qd, uz * qd
            # v += S qd; a += S qdd + v x (S qd), S = (0, u) revolute, (u, 0) prismatic
            if revolute[i]:
                tv, tm, tc = v_a, am_a, ac_a
            else:
                tv, tm, tc = v_l, am_l, ac_l
            tv[j, 0] += w0
            tv[j, 1] += w1
            tv[j, 2] += w2
            tm[j, 0] += ux * qd
            tm[j, 1] += uy * qd
            tm[j, 2] += uz * qd
            tc[j, 0] += ux * qdd
            tc[j, 1] += uy * qdd
            tc[j, 2] += uz * qdd
            if revolute[i]:  # (v_l, v_a) x (0, w) = (v_l x w, v_a x w)
                _add_cross(ac_l, v_l, j, w0, w1, w2)
                _add_cross(ac_a, v_a, j, w0, w1, w2)
            else:  # (v_l, v_a) x (w, 0) = (v_a x w, 0)
                _add_cross(ac_l, v_a, j, w0, w1, w2)
            _inertia_times(mass, com, inertia, i, ag_l, ag_a, fg_l, fg_a)
            _inertia_times(mass, com, inertia, i, am_l, am_a, fm_l, fm_a)
            _inertia_times(mass, com, inertia, i, ac_l, ac_a, fc_l, fc_a)
            # f += v x* (I v)
            _inertia_times(mass, com, inertia, i, v_l, v_a, h_l, h_a)
            vl0, vl1, vl2 = v_l[j, 0], v_l[j, 1], v_l[j, 2]
            va0, va1, va2 = v_a[j, 0], v_a[j, 1], v_a[j, 2]
            hl0, hl1, hl2 = h_l[j, 0], h_l[j, 1], h_l[j, 2]
            ha0, ha1, ha2 = h_a[j, 0], h_a[j, 1], h_a[j, 2]
            fc_l[j, 0] += va1 * hl2 - va2 * hl1
            fc_l[j, 1] += va2 * hl0 - va0 * hl2
            fc_l[j, 2] += va0 * hl1 - va1 * hl0
            fc_a[j, 0] += va1 * ha2 - va2 * ha1 + vl1 * hl2 - vl2 * hl1
            fc_a[j, 1] += va2 * ha0 - va0 * ha2 + vl2 * hl0 - vl0 * hl2
            fc_a[j, 2] += va0 * ha1 - va1 * ha0 + vl0 * hl1 - vl1 * hl0
        # backward: joint torques, then each body's force onto its parent
        for i in range(n - 1, -1, -1):
            j = i + 1
            ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
            if revolute[i]:
                gi = ux * fg_a[j, 0] + uy * fg_a[j, 1] + uz * fg_a[j, 2]
                mi = ux * fm_a[j, 0] + uy * fm_a[j, 1] + uz * fm_a[j, 2]
                ci = ux * fc_a[j, 0] + uy * fc_a[j, 1] + uz * fc_a[j, 2]
            else:
                gi = ux * fg_l[j, 0] + uy * fg_l[j, 1] + uz * fg_l[j, 2]
                mi = ux * fm_l[j, 0] + uy * fm_l[j, 1] + uz * fm_l[j, 2]
                ci = ux * fc_l[j, 0] + uy * fc_l[j, 1] + uz * fc_l[j, 2]
            g_out[k, i] = gi
            m_out[k, i] = mi + armature[i] * dq[k, i]
            c_out[k, i] = ci + armature[i] * ddq[k, i]
            if i > 0:
                _to_parent(R, p, i, fg_l, fg_a)
                _to_parent(R, p, i, fm_l, fm_a)
                _to_parent(R, p, i, fc_l, fc_a)
