"""Third-order limits: joint jerk and joint torque rate (order 3).

Along a path q(s) with ``a = sdot^2``, ``b = sddot`` and ``c = db/ds`` (so
``sdddot = c sdot``), both quantities have one form::

    quantity = sqrt(a) * (A a + B b + C c + D)

================  ==========  ================  =====  =====  ==================
class             quantity    A                 B      C      D
================  ==========  ================  =====  =====  ==================
JerkLimit         qddd        q'''              3 q''  q'     0
TorqueRateLimit   d tau / dt  c'                m'+2c  m      g'
================  ==========  ================  =====  =====  ==================

(``tau = m b + c a + g`` with ``m, c, g`` from :meth:`toptour.model.Robot.path_dynamics`;
primes are d/ds along the path, taken on the interval's own segment.) The form is not convex
in ``(a, b, c)``: ``A a + B b + C c + D <= hi / sqrt(a)`` bounds an affine function by a
convex one. :mod:`toptour.topp.sequential` restricts it to a convex set around a reference
profile (the tangent of ``hi / sqrt(a)``, which lies below it) and solves a sequence of such
programs. The rows here are only the coefficients; no solver reads them as ``(a, b)`` rows.

A third-order limit needs a path whose ``q''`` is continuous (joint accelerations jump where
``q''`` jumps unless the arm stops there): the C2 cubic spline (``path="cubic"``), not the
paper's C1 Hermite path.

Units: jerk limits in rad/s^3, torque-rate limits in N·m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ProblemError
from .base import THIRD_ORDER, PathData
from .limits import _JointBounds

#: step in s of the central differences that give m', c', g' (s runs over [0, 1])
FD_STEP = 1e-5


def path_derivatives(path, s, segment, shift: float = 0.0):
    """``q, q', q'', q'''`` at ``s + shift`` on each point's own segment polynomial.

    The segment's cubic is evaluated as a polynomial (it may be extrapolated a little
    beyond its ends, as the central differences at a knot need). Each array (E, n).
    """
    s = np.asarray(s, dtype=float)
    seg = np.asarray(segment)
    c = path.coeffs[seg]  # (E, 4, n)
    t = (s + shift - path.knots[seg])[:, None]
    q = c[:, 0] + t * (c[:, 1] + t * (c[:, 2] + t * c[:, 3]))
    dq = c[:, 1] + t * (2 * c[:, 2] + 3 * t * c[:, 3])
    ddq = 2 * c[:, 2] + 6 * t * c[:, 3]
    dddq = np.broadcast_to(6 * c[:, 3], q.shape)
    return q, dq, ddq, dddq


def dynamics_derivatives(data: PathData):
    """``m, c, g`` and their s-derivatives ``m', c', g'`` at ``data``'s points, each (E, n).

    The derivatives are central differences of step :data:`FD_STEP` in s on the point's own
    segment (truncation error ~1e-10 relative on the paths toptour builds).
    """
    m, c, g = data.dynamics
    h = FD_STEP
    out = []
    for shift in (h, -h):
        q, dq, ddq, _ = path_derivatives(data.path, data.s, data.segment, shift)
        out.append(data.robot.path_dynamics(q, dq, ddq))
    (mp, cp, gp), (mm, cm, gm) = out
    return m, c, g, (mp - mm) / (2 * h), (cp - cm) / (2 * h), (gp - gm) / (2 * h)


@dataclass(frozen=True, eq=False)
class ThirdOrderRows:
    """Coefficients of third-order rows at ``E`` points: ``lo <= sqrt(a) (A a + B b + C c + D)
    <= hi`` with ``c = db/ds``.

    Attributes
    ----------
    A, B, C, D, lo, hi : arrays (E, R)
        ``lo < 0 < hi`` (``-inf`` / ``inf`` for no bound on that side).
    names, families : tuple of str (R,)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    names: tuple[str, ...]
    families: tuple[str, ...]

    @property
    def n_rows(self) -> int:
        return len(self.names)

    @classmethod
    def concat(cls, parts: list[ThirdOrderRows], E: int) -> ThirdOrderRows:
        parts = [p for p in parts if p.n_rows]
        if not parts:
            z = np.zeros((E, 0))
            return cls(z, z, z, z, z, z, (), ())
        cat = np.concatenate
        return cls(*(cat([getattr(p, f) for p in parts], axis=1)
                     for f in ("A", "B", "C", "D", "lo", "hi")),
                   names=sum((p.names for p in parts), ()),
                   families=sum((p.families for p in parts), ()))

    def values(self, a, b, sdddot) -> np.ndarray:
        """The physical quantities (E, R) for ``a``, ``b`` and ``sdddot = c sdot`` (E,).

        Written with ``sdddot`` so that it stays finite where ``a -> 0`` and ``c -> inf``
        (a start from rest with bounded jerk).
        """
        a = np.maximum(np.asarray(a, float), 0.0)[:, None]
        b = np.asarray(b, float)[:, None]
        j = np.asarray(sdddot, float)[:, None]
        r = np.sqrt(a)
        return r * (self.A * a + self.B * b + self.D) + self.C * j

    def ratios(self, a, b, sdddot) -> np.ndarray:
        """Each row's use of its limit (E, R): 1.0 at the limit."""
        v = self.values(a, b, sdddot)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(v >= 0, v / self.hi, v / self.lo)
        return np.where(np.isnan(r), 0.0, r)


class _ThirdOrderBounds(_JointBounds):
    """A per-joint two-sided third-order limit, ``lower < 0 < upper``."""

    order = THIRD_ORDER
    field_name = ""

    def __post_init__(self):
        bad = np.flatnonzero(~((self.lower < 0) & (self.upper > 0)))
        if bad.size:
            j = int(bad[0])
            raise ProblemError(
                f"{self.field_name}[:, {j}]: a {self.family} limit must allow both signs "
                f"(lower < 0 < upper), got [{self.lower[j]}, {self.upper[j]}]")

    def coefficients(self, data: PathData):
        """(A, B, C, D), each (E, n)."""
        raise NotImplementedError

    def rows3(self, data: PathData) -> ThirdOrderRows:
        """The coefficients at ``data``'s points; joints with no finite bound are left out."""
        A, B, C, D = self.coefficients(data)
        keep = np.isfinite(self.lower) | np.isfinite(self.upper)
        E = data.n_points
        cols = np.flatnonzero(keep)
        lo = np.broadcast_to(self.lower[cols], (E, cols.size)).copy()
        hi = np.broadcast_to(self.upper[cols], (E, cols.size)).copy()
        names = tuple(self.names()[j] for j in cols)
        return ThirdOrderRows(A=A[:, cols], B=B[:, cols], C=C[:, cols], D=D[:, cols], lo=lo,
                              hi=hi, names=names, families=(self.family,) * cols.size)


class JerkLimit(_ThirdOrderBounds):
    """Joint jerk bounds ``lower <= qddd <= upper`` (rad/s^3), ``lower < 0 < upper``.

    ``qddd = q''' sdot^3 + 3 q'' sdot sddot + q' sdddot = sqrt(a) (q''' a + 3 q'' b + q' c)``.
    """

    family, unit, field_name = "jerk", "rad/s^3", "jerk_limit"

    def coefficients(self, data: PathData):
        _, dq, ddq, dddq = path_derivatives(data.path, data.s, data.segment)
        return dddq, 3 * ddq, dq, np.zeros_like(dq)


class TorqueRateLimit(_ThirdOrderBounds):
    """Joint torque-rate bounds ``lower <= d tau / dt <= upper`` (N·m/s).

    ``tau = m b + c a + g`` along the path, so
    ``d tau / dt = sdot (m' b + m c + c' a + 2 c b + g') = sqrt(a) (c' a + (m' + 2 c) b
    + m c_s + g')`` with ``c_s = db/ds``.
    """

    family, unit, field_name = "torque_rate", "N·m/s", "torque_rate_limit"

    def coefficients(self, data: PathData):
        m, c, _, dm, dc, dg = dynamics_derivatives(data)
        return dc, dm + 2 * c, m, dg


def third_order_rows(constraints, data: PathData) -> ThirdOrderRows:
    """The rows of every third-order constraint in ``constraints`` at ``data``'s points."""
    return ThirdOrderRows.concat([c.rows3(data) for c in constraints
                                  if c.order == THIRD_ORDER], data.n_points)


def q2_jump(path) -> float:
    """Largest jump of q'' at an interior knot, relative to the path's largest |q''|."""
    if path.n_segments < 2:
        return 0.0
    knots = path.knots[1:-1]
    k = np.arange(1, path.n_segments)
    _, _, left, _ = path_derivatives(path, knots, k - 1)
    _, _, right, _ = path_derivatives(path, knots, k)
    scale = max(np.abs(path.coeffs[:, 2]).max() * 2, np.abs(path.coeffs[:, 3]).max() * 6, 1e-300)
    return float(np.abs(right - left).max() / scale)


__all__ = ["FD_STEP", "JerkLimit", "ThirdOrderRows", "TorqueRateLimit", "dynamics_derivatives",
           "path_derivatives", "q2_jump", "third_order_rows"]
