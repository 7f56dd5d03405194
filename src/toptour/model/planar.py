"""The paper's planar two-link arm (section 4), in a textbook and a paper-as-printed variant."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_float_array, as_positive_float
from ..errors import ProblemError
from .robot import Robot, as_rows


@dataclass(frozen=True)
class PlanarTwoLink(Robot):
    """Planar two-link arm with point masses at the link ends, gravity along -y.

    Joint 1 turns link 1 about the base (the origin), joint 2 turns link 2 relative to link 1;
    angles in rad, ``q1`` measured from the +x axis. The tool is the end of link 2::

        x = l1 cos q1 + l2 cos(q1 + q2),   y = l1 sin q1 + l2 sin(q1 + q2).

    Parameters
    ----------
    l1, l2 : float
        Link lengths (m). Defaults are the paper's 1.0 and 0.8.
    m1, m2 : float
        Point masses at the ends of link 1 and link 2 (kg). Defaults 1.5 and 2.5.
    g : float
        Gravitational acceleration (m/s^2) along -y. Default 9.81.
    model : {"textbook", "paper"}
        ``"textbook"``: the standard rigid-body equations of this arm::

            M = [[(m1+m2) l1^2 + m2 l2^2 + 2 m2 l1 l2 cos q2,  m2 l2^2 + m2 l1 l2 cos q2],
                 [m2 l2^2 + m2 l1 l2 cos q2,                     m2 l2^2]]
            C qd = [-h (2 qd1 qd2 + qd2^2),  h qd1^2],   h = m2 l1 l2 sin q2
            G = g [(m1+m2) l1 cos q1 + m2 l2 cos(q1+q2),  m2 l2 cos(q1+q2)]

        ``"paper"``: section 4's equations exactly as printed, which differ in two places:
        ``gamma1 = (m1+m2) l1 cos(q2) + m2 l2 cos(q1+q2)`` (cos q2 where the textbook has
        cos q1), and the Coriolis vector ``[-h qd1^2 - 2 h qd1 qd2,  h qd2^2]`` (indices swapped
        against the textbook). The paper's version is not the dynamics of any arm with these
        masses (its gravity term is not the gradient of a potential); it is kept so that the
        paper's numbers can be compared under its own model.
    """

    l1: float = 1.0
    l2: float = 0.8
    m1: float = 1.5
    m2: float = 2.5
    g: float = 9.81
    model: str = "textbook"

    n_dof = 2

    def __post_init__(self):
        for name in ("l1", "l2", "m1", "m2"):
            object.__setattr__(self, name, as_positive_float(name, getattr(self, name)))
        object.__setattr__(self, "g", as_positive_float("g", self.g, allow_zero=True))
        if self.model not in ("textbook", "paper"):
            raise ProblemError(f"model: unknown value {self.model!r}; choose 'textbook' or 'paper'")

    def describe(self) -> dict:
        return {"type": "planar_two_link", "l1": self.l1, "l2": self.l2, "m1": self.m1,
                "m2": self.m2, "g": self.g, "model": self.model}

    # -- dynamics ---------------------------------------------------------------------------
    def _terms(self, q, qd):
        """Inertia entries, Coriolis/centrifugal vector at ``qd`` and gravity, each (K,)."""
        l1, l2, m1, m2, g = self.l1, self.l2, self.m1, self.m2, self.g
        c2 = np.cos(q[:, 1])
        c12 = np.cos(q[:, 0] + q[:, 1])
        m11 = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2
        m12 = m2 * l2**2 + m2 * l1 * l2 * c2
        m22 = np.full_like(c2, m2 * l2**2)
        h = m2 * l1 * l2 * np.sin(q[:, 1])
        v1, v2 = qd[:, 0], qd[:, 1]
        if self.model == "textbook":
            cor1 = -h * (2 * v1 * v2 + v2**2)
            cor2 = h * v1**2
            grav1 = g * ((m1 + m2) * l1 * np.cos(q[:, 0]) + m2 * l2 * c12)
        else:  # as printed in the paper
            cor1 = -h * v1**2 - 2 * h * v1 * v2
            cor2 = h * v2**2
            grav1 = g * ((m1 + m2) * l1 * c2 + m2 * l2 * c12)
        return m11, m12, m22, cor1, cor2, grav1, g * m2 * l2 * c12

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Joint torques (N·m), shape ``(K, 2)``; see the class docstring for the model."""
        q, single = as_rows(q, 2)
        qd, _ = as_rows(qd, 2, "qd")
        qdd, _ = as_rows(qdd, 2, "qdd")
        m11, m12, m22, cor1, cor2, grav1, grav2 = self._terms(q, qd)
        tau = np.empty_like(q)
        tau[:, 0] = m11 * qdd[:, 0] + m12 * qdd[:, 1] + cor1 + grav1
        tau[:, 1] = m12 * qdd[:, 0] + m22 * qdd[:, 1] + cor2 + grav2
        return tau[0] if single else tau

    def path_dynamics(self, q, dq, ddq):
        """``m, c, g`` of ``tau = m b + c a + g`` in closed form (one pass of trigonometry).

        ``m = M q'``, ``c = M q'' + C(q, q') q'``, ``g = G``: the same values as the generic
        :meth:`Robot.path_dynamics` (three inverse-dynamics calls), which a test checks;
        shapes (K, 2), N·m.
        """
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        ddq = np.asarray(ddq, dtype=float)
        m11, m12, m22, cor1, cor2, grav1, grav2 = self._terms(q, dq)
        v1, v2 = dq[:, 0], dq[:, 1]
        m = np.column_stack([m11 * v1 + m12 * v2, m12 * v1 + m22 * v2])
        c = np.column_stack([m11 * ddq[:, 0] + m12 * ddq[:, 1] + cor1,
                             m12 * ddq[:, 0] + m22 * ddq[:, 1] + cor2])
        return m, c, np.column_stack([grav1, grav2])

    def mass_matrix(self, q) -> np.ndarray:
        """Inertia matrix ``M(q)``, shape ``(K, 2, 2)`` in kg·m^2 (same in both variants)."""
        q, single = as_rows(q, 2)
        c2 = np.cos(q[:, 1])
        l1, l2, m1, m2 = self.l1, self.l2, self.m1, self.m2
        M = np.empty((q.shape[0], 2, 2))
        M[:, 0, 0] = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2
        M[:, 0, 1] = M[:, 1, 0] = m2 * l2**2 + m2 * l1 * l2 * c2
        M[:, 1, 1] = m2 * l2**2
        return M[0] if single else M

    # -- kinematics -------------------------------------------------------------------------
    def forward_kinematics(self, q) -> np.ndarray:
        """Tool position (m), shape ``(K, 2)``."""
        q, single = as_rows(q, 2)
        q12 = q[:, 0] + q[:, 1]
        p = np.stack(
            [self.l1 * np.cos(q[:, 0]) + self.l2 * np.cos(q12),
             self.l1 * np.sin(q[:, 0]) + self.l2 * np.sin(q12)], axis=1)
        return p[0] if single else p

    def jacobian(self, q) -> np.ndarray:
        """Tool linear Jacobian (m/rad), shape ``(K, 2, 2)``."""
        q, single = as_rows(q, 2)
        q12 = q[:, 0] + q[:, 1]
        s1, c1 = np.sin(q[:, 0]), np.cos(q[:, 0])
        s12, c12 = np.sin(q12), np.cos(q12)
        J = np.empty((q.shape[0], 2, 2))
        J[:, 0, 0] = -self.l1 * s1 - self.l2 * s12
        J[:, 0, 1] = -self.l2 * s12
        J[:, 1, 0] = self.l1 * c1 + self.l2 * c12
        J[:, 1, 1] = self.l2 * c12
        return J[0] if single else J

    def ik_branch(self, p, elbow: int = +1) -> np.ndarray:
        """Closed-form IK: the joint angles of one elbow branch reaching tool position(s) ``p``.

        Parameters
        ----------
        p : array, shape (2,) or (K, 2)
            Tool positions (m).
        elbow : {+1, -1}
            IK branch: ``+1`` gives ``q2 >= 0``, ``-1`` gives ``q2 <= 0`` (the paper does not
            say which branch it used).

        Returns
        -------
        q : array, shape (2,) or (K, 2)
            ``q1`` is the atan2 principal value in (-pi, pi]; ``q2 = elbow * arccos(...)``.

        Raises
        ------
        ProblemError
            If a point is outside the reachable annulus ``|l1 - l2| <= r <= l1 + l2``; the
            message names the point's index and its distance from the base.
        """
        if elbow not in (1, -1):
            raise ProblemError(f"elbow: must be +1 or -1, got {elbow!r}")
        arr = as_float_array("points", p)
        single = arr.ndim == 1
        pts = np.atleast_2d(arr)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ProblemError(f"points: expected shape (K, 2) or (2,), got {arr.shape}")
        l1, l2 = self.l1, self.l2
        r2 = np.sum(pts**2, axis=1)
        cos2 = (r2 - l1**2 - l2**2) / (2 * l1 * l2)
        tol = 1e-12
        bad = np.flatnonzero(np.abs(cos2) > 1 + tol)
        if bad.size:
            i = int(bad[0])
            r = float(np.sqrt(r2[i]))
            edge = l1 + l2 if r > l1 + l2 else abs(l1 - l2)
            raise ProblemError(
                f"points[{i}] = {pts[i].tolist()} is unreachable: its distance from the base is "
                f"{r:.15g} m, {abs(r - edge):.3g} m {'beyond' if r > edge else 'inside'} the "
                f"reachable annulus [{abs(l1 - l2):.15g}, {l1 + l2:.15g}] m")
        q2 = elbow * np.arccos(np.clip(cos2, -1.0, 1.0))
        q1 = np.arctan2(pts[:, 1], pts[:, 0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q1 = wrap_to_pi(q1)
        q = np.stack([q1, q2], axis=1)
        return q[0] if single else q


def wrap_to_pi(x):
    """Wrap angles (rad) into (-pi, pi]."""
    y = np.mod(np.asarray(x, dtype=float) + np.pi, 2 * np.pi) - np.pi
    return np.where(y <= -np.pi, y + 2 * np.pi, y)
