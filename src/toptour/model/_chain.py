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
