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
    K = q.shape[0]
    m = idx_v.size
    R = np.empty((3, 3))
    Rn = np.empty((3, 3))
    G = np.empty((3, 3))
    p = np.empty(3)
    w = np.empty((m, 3))
    pj = np.empty((m, 3))
    for k in range(K):
        for a in range(3):
            p[a] = 0.0
            for b in range(3):
                R[a, b] = 1.0 if a == b else 0.0
        for i in range(m):
            # placement: p += R place_p, R = R place_R
            for a in range(3):
                p[a] += R[a, 0] * place_p[i, 0] + R[a, 1] * place_p[i, 1] + R[a, 2] * place_p[i, 2]
            for a in range(3):
                for b in range(3):
                    Rn[a, b] = (R[a, 0] * place_R[i, 0, b] + R[a, 1] * place_R[i, 1, b]
                                + R[a, 2] * place_R[i, 2, b])
            x = q[k, idx_v[i]]
            ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
            if revolute[i]:
                s, c = math.sin(x), math.cos(x)
                t = 1.0 - c
                # Rodrigues: I + s [u]x + (1 - c) [u]x^2
                G[0, 0] = 1.0 + t * (-(uy * uy) - uz * uz)
                G[0, 1] = -s * uz + t * (ux * uy)
                G[0, 2] = s * uy + t * (ux * uz)
                G[1, 0] = s * uz + t * (ux * uy)
                G[1, 1] = 1.0 + t * (-(ux * ux) - uz * uz)
                G[1, 2] = -s * ux + t * (uy * uz)
                G[2, 0] = -s * uy + t * (ux * uz)
                G[2, 1] = s * ux + t * (uy * uz)
                G[2, 2] = 1.0 + t * (-(ux * ux) - uy * uy)
                for a in range(3):
                    for b in range(3):
                        R[a, b] = Rn[a, 0] * G[0, b] + Rn[a, 1] * G[1, b] + Rn[a, 2] * G[2, b]
            else:
                for a in range(3):
                    for b in range(3):
                        R[a, b] = Rn[a, b]
                for a in range(3):
                    p[a] += (R[a, 0] * ux + R[a, 1] * uy + R[a, 2] * uz) * x
            for a in range(3):
                w[i, a] = R[a, 0] * ux + R[a, 1] * uy + R[a, 2] * uz
                pj[i, a] = p[a]
        t0 = p[0] + R[0, 0] * tool_p[0] + R[0, 1] * tool_p[1] + R[0, 2] * tool_p[2]
        t1 = p[1] + R[1, 0] * tool_p[0] + R[1, 1] * tool_p[1] + R[1, 2] * tool_p[2]
        t2 = p[2] + R[2, 0] * tool_p[0] + R[2, 1] * tool_p[1] + R[2, 2] * tool_p[2]
        for i in range(m):
            col = idx_v[i]
            if revolute[i]:
                d0, d1, d2 = t0 - pj[i, 0], t1 - pj[i, 1], t2 - pj[i, 2]
                J[k, 0, col] = w[i, 1] * d2 - w[i, 2] * d1
                J[k, 1, col] = w[i, 2] * d0 - w[i, 0] * d2
                J[k, 2, col] = w[i, 0] * d1 - w[i, 1] * d0
                J[k, 3, col] = w[i, 0]
                J[k, 4, col] = w[i, 1]
                J[k, 5, col] = w[i, 2]
            else:
                J[k, 0, col] = w[i, 0]
                J[k, 1, col] = w[i, 1]
                J[k, 2, col] = w[i, 2]


@njit(cache=True)
def _to_child(R, p, lin, ang, out_lin, out_ang):
    """A motion (lin, ang) at the parent's origin, as seen at the child's (R, p: the child's
    frame in the parent's): ``ang' = R^T ang``, ``lin' = R^T (lin + ang x p)``."""
    x0 = lin[0] + ang[1] * p[2] - ang[2] * p[1]
    x1 = lin[1] + ang[2] * p[0] - ang[0] * p[2]
    x2 = lin[2] + ang[0] * p[1] - ang[1] * p[0]
    for a in range(3):
        out_lin[a] = R[0, a] * x0 + R[1, a] * x1 + R[2, a] * x2
        out_ang[a] = R[0, a] * ang[0] + R[1, a] * ang[1] + R[2, a] * ang[2]


@njit(cache=True)
def _inertia_times(mass, com, Ic, lin, ang, f_lin, f_ang):
    """The spatial inertia (mass, centre of mass ``com``, rotational inertia ``Ic`` about it)
    times a motion: ``f_lin = m (lin - com x ang)``, ``f_ang = Ic ang + com x f_lin``."""
    f_lin[0] = mass * (lin[0] - (com[1] * ang[2] - com[2] * ang[1]))
    f_lin[1] = mass * (lin[1] - (com[2] * ang[0] - com[0] * ang[2]))
    f_lin[2] = mass * (lin[2] - (com[0] * ang[1] - com[1] * ang[0]))
    for a in range(3):
        f_ang[a] = Ic[a, 0] * ang[0] + Ic[a, 1] * ang[1] + Ic[a, 2] * ang[2]
    f_ang[0] += com[1] * f_lin[2] - com[2] * f_lin[1]
    f_ang[1] += com[2] * f_lin[0] - com[0] * f_lin[2]
    f_ang[2] += com[0] * f_lin[1] - com[1] * f_lin[0]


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
    ag_l = np.empty((n, 3))
    ag_a = np.empty((n, 3))
    am_l = np.empty((n, 3))
    am_a = np.empty((n, 3))
    ac_l = np.empty((n, 3))
    ac_a = np.empty((n, 3))
    v_l = np.empty((n, 3))
    v_a = np.empty((n, 3))
    fg_l = np.empty((n, 3))
    fg_a = np.empty((n, 3))
    fm_l = np.empty((n, 3))
    fm_a = np.empty((n, 3))
    fc_l = np.empty((n, 3))
    fc_a = np.empty((n, 3))
    zero = np.zeros(3)
    base_g = np.empty(3)
    for a in range(3):
        base_g[a] = -gravity[a]
    h_l = np.empty(3)
    h_a = np.empty(3)
    t_l = np.empty(3)
    t_a = np.empty(3)
    for k in range(K):
        # forward: the joint transforms, then the three passes' motions and body forces
        for i in range(n):
            x = q[k, i]
            ux, uy, uz = axis[i, 0], axis[i, 1], axis[i, 2]
            if revolute[i]:
                s, c = math.sin(x), math.cos(x)
                t = 1.0 - c
                G[0, 0] = 1.0 + t * (-(uy * uy) - uz * uz)
                G[0, 1] = -s * uz + t * (ux * uy)
                G[0, 2] = s * uy + t * (ux * uz)
                G[1, 0] = s * uz + t * (ux * uy)
                G[1, 1] = 1.0 + t * (-(ux * ux) - uz * uz)
                G[1, 2] = -s * ux + t * (uy * uz)
                G[2, 0] = -s * uy + t * (ux * uz)
                G[2, 1] = s * ux + t * (uy * uz)
                G[2, 2] = 1.0 + t * (-(ux * ux) - uy * uy)
                for a in range(3):
                    p[i, a] = place_p[i, a]
                    for b in range(3):
                        R[i, a, b] = (place_R[i, a, 0] * G[0, b] + place_R[i, a, 1] * G[1, b]
                                      + place_R[i, a, 2] * G[2, b])
            else:
                for a in range(3):
                    p[i, a] = place_p[i, a] + (place_R[i, a, 0] * ux + place_R[i, a, 1] * uy
                                               + place_R[i, a, 2] * uz) * x
                    for b in range(3):
                        R[i, a, b] = place_R[i, a, b]
            Ri, pi = R[i], p[i]
            if i == 0:
                _to_child(Ri, pi, base_g, zero, ag_l[i], ag_a[i])
                _to_child(Ri, pi, zero, zero, am_l[i], am_a[i])
                _to_child(Ri, pi, zero, zero, ac_l[i], ac_a[i])
                _to_child(Ri, pi, zero, zero, v_l[i], v_a[i])
            else:
                _to_child(Ri, pi, ag_l[i - 1], ag_a[i - 1], ag_l[i], ag_a[i])
                _to_child(Ri, pi, am_l[i - 1], am_a[i - 1], am_l[i], am_a[i])
                _to_child(Ri, pi, ac_l[i - 1], ac_a[i - 1], ac_l[i], ac_a[i])
                _to_child(Ri, pi, v_l[i - 1], v_a[i - 1], v_l[i], v_a[i])
            qd, qdd, qdd_m = dq[k, i], ddq[k, i], dq[k, i]
            if revolute[i]:
                # S = (0, u): v += S qd; a += S qdd + v x (S qd)
                for a in range(3):
                    v_a[i, a] += axis[i, a] * qd
                    am_a[i, a] += axis[i, a] * qdd_m
                    ac_a[i, a] += axis[i, a] * qdd
                w0, w1, w2 = axis[i, 0] * qd, axis[i, 1] * qd, axis[i, 2] * qd
                vl, va = v_l[i], v_a[i]
                ac_l[i, 0] += vl[1] * w2 - vl[2] * w1
                ac_l[i, 1] += vl[2] * w0 - vl[0] * w2
                ac_l[i, 2] += vl[0] * w1 - vl[1] * w0
                ac_a[i, 0] += va[1] * w2 - va[2] * w1
                ac_a[i, 1] += va[2] * w0 - va[0] * w2
                ac_a[i, 2] += va[0] * w1 - va[1] * w0
            else:
                # S = (u, 0)
                for a in range(3):
                    v_l[i, a] += axis[i, a] * qd
                    am_l[i, a] += axis[i, a] * qdd_m
                    ac_l[i, a] += axis[i, a] * qdd
                w0, w1, w2 = axis[i, 0] * qd, axis[i, 1] * qd, axis[i, 2] * qd
                va = v_a[i]
                ac_l[i, 0] += va[1] * w2 - va[2] * w1
                ac_l[i, 1] += va[2] * w0 - va[0] * w2
                ac_l[i, 2] += va[0] * w1 - va[1] * w0
            _inertia_times(mass[i], com[i], inertia[i], ag_l[i], ag_a[i], fg_l[i], fg_a[i])
            _inertia_times(mass[i], com[i], inertia[i], am_l[i], am_a[i], fm_l[i], fm_a[i])
            _inertia_times(mass[i], com[i], inertia[i], ac_l[i], ac_a[i], fc_l[i], fc_a[i])
            # f += v x* (I v)
            _inertia_times(mass[i], com[i], inertia[i], v_l[i], v_a[i], h_l, h_a)
            vl, va = v_l[i], v_a[i]
            fc_l[i, 0] += va[1] * h_l[2] - va[2] * h_l[1]
            fc_l[i, 1] += va[2] * h_l[0] - va[0] * h_l[2]
            fc_l[i, 2] += va[0] * h_l[1] - va[1] * h_l[0]
            fc_a[i, 0] += va[1] * h_a[2] - va[2] * h_a[1] + vl[1] * h_l[2] - vl[2] * h_l[1]
            fc_a[i, 1] += va[2] * h_a[0] - va[0] * h_a[2] + vl[2] * h_l[0] - vl[0] * h_l[2]
            fc_a[i, 2] += va[0] * h_a[1] - va[1] * h_a[0] + vl[0] * h_l[1] - vl[1] * h_l[0]
        # backward: joint torques, then each body's force onto its parent
        for i in range(n - 1, -1, -1):
            if revolute[i]:
                gi = axis[i, 0] * fg_a[i, 0] + axis[i, 1] * fg_a[i, 1] + axis[i, 2] * fg_a[i, 2]
                mi = axis[i, 0] * fm_a[i, 0] + axis[i, 1] * fm_a[i, 1] + axis[i, 2] * fm_a[i, 2]
                ci = axis[i, 0] * fc_a[i, 0] + axis[i, 1] * fc_a[i, 1] + axis[i, 2] * fc_a[i, 2]
            else:
                gi = axis[i, 0] * fg_l[i, 0] + axis[i, 1] * fg_l[i, 1] + axis[i, 2] * fg_l[i, 2]
                mi = axis[i, 0] * fm_l[i, 0] + axis[i, 1] * fm_l[i, 1] + axis[i, 2] * fm_l[i, 2]
                ci = axis[i, 0] * fc_l[i, 0] + axis[i, 1] * fc_l[i, 1] + axis[i, 2] * fc_l[i, 2]
            g_out[k, i] = gi
            m_out[k, i] = mi + armature[i] * dq[k, i]
            c_out[k, i] = ci + armature[i] * ddq[k, i]
            if i == 0:
                continue
            Ri, pi = R[i], p[i]
            for fl, fa in ((fg_l, fg_a), (fm_l, fm_a), (fc_l, fc_a)):
                for a in range(3):
                    t_l[a] = Ri[a, 0] * fl[i, 0] + Ri[a, 1] * fl[i, 1] + Ri[a, 2] * fl[i, 2]
                    t_a[a] = Ri[a, 0] * fa[i, 0] + Ri[a, 1] * fa[i, 1] + Ri[a, 2] * fa[i, 2]
                fl[i - 1, 0] += t_l[0]
                fl[i - 1, 1] += t_l[1]
                fl[i - 1, 2] += t_l[2]
                fa[i - 1, 0] += t_a[0] + pi[1] * t_l[2] - pi[2] * t_l[1]
                fa[i - 1, 1] += t_a[1] + pi[2] * t_l[0] - pi[0] * t_l[2]
                fa[i - 1, 2] += t_a[2] + pi[0] * t_l[1] - pi[1] * t_l[0]
