"""Joint-space paths through ordered points.

The paper's path (section 3, eq. 5-7) is a cubic Hermite spline on uniform knots
``s_i = i / (n_c - 1)`` (0-based here) with three-point finite-difference tangents and one-sided
tangents at the two ends. Such a path is C1, not C2 as the paper states: q'' jumps at the
knots. Evaluation at a knot therefore takes a side: the segment to its right (default) or to
its left. :class:`CubicSplinePath` is the C2 alternative (scipy's not-a-knot cubic spline).

Both are stored as one cubic polynomial per segment in the local variable ``t = s - s_i``:
``q(s) = sum_j coeffs[i, j] t^j``, shape ``(n_c - 1, 4, n)``; evaluation is vectorized.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .._validate import as_float_array
from ..errors import ProblemError


def _check_points(points) -> np.ndarray:
    Q = as_float_array("points", points, ndim=2)
    if Q.shape[0] < 2:
        raise ProblemError(f"points: need at least 2 points, got {Q.shape[0]}")
    if Q.shape[1] < 1:
        raise ProblemError(f"points: need at least 1 joint, got shape {Q.shape}")
    step = np.max(np.abs(np.diff(Q, axis=0)), axis=1)
    dup = np.flatnonzero(step == 0)
    if dup.size:
        i = int(dup[0])
        raise ProblemError(
            f"points[{i}] and points[{i + 1}] coincide ({Q[i].tolist()}): a zero-length segment")
    return Q


def _check_knots(knots, n_c: int) -> np.ndarray:
    if knots is None:
        return np.linspace(0.0, 1.0, n_c)
    s = as_float_array("knots", knots, shape=(n_c,))
    if s[0] != 0.0 or s[-1] != 1.0 or np.any(np.diff(s) <= 0):
        raise ProblemError(f"knots: must increase strictly from 0 to 1, got {s.tolist()}")
    return s


@dataclass(frozen=True, eq=False)
class PiecewiseCubicPath:
    """A C1 (or smoother) piecewise-cubic joint path q(s), s in [0, 1].

    Attributes
    ----------
    knots : array, shape (n_c,)
        Path parameter of each point, 0 = knots[0] < ... < knots[-1] = 1.
    points : array, shape (n_c, n)
        Joint positions (rad) the path passes, in visiting order.
    coeffs : array, shape (n_c - 1, 4, n)
        Polynomial coefficients per segment in ``t = s - knots[i]``.
    """

    knots: np.ndarray
    points: np.ndarray
    coeffs: np.ndarray = field(repr=False)

    @property
    def n_dof(self) -> int:
        return self.points.shape[1]

    @property
    def n_segments(self) -> int:
        return self.coeffs.shape[0]

    def segment_index(self, s, side: str = "right") -> np.ndarray:
        """Segment of each ``s``; at a knot, ``side`` picks the segment to its right or left."""
        s = np.asarray(s, dtype=float)
        if side not in ("right", "left"):
            raise ProblemError(f"side: must be 'right' or 'left', got {side!r}")
        idx = np.searchsorted(self.knots, s, side=side) - 1
        return np.clip(idx, 0, self.n_segments - 1)

    def evaluate(self, s, segment=None, side: str = "right"):
        """Path position and its first two derivatives at ``s``.

        Parameters
        ----------
        s : array, shape (K,)
            Path parameter values in [0, 1].
        segment : int array, shape (K,), optional
            Segment to evaluate each ``s`` on (lets a caller take one-sided values at knots).
            Default: :meth:`segment_index` with ``side``.

        Returns
        -------
        q, dq, ddq : arrays, shape (K, n)
            q(s) in rad, q'(s) = dq/ds and q''(s) = d^2q/ds^2.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if np.any(s < -1e-12) or np.any(s > 1 + 1e-12) or np.isnan(s).any():
            raise ProblemError(f"s: path parameter must lie in [0, 1], got {s.min()}..{s.max()}")
        seg = self.segment_index(s, side) if segment is None else np.asarray(segment)
        t = (s - self.knots[seg])[:, None]
        return cubic_derivatives(*(c[seg] for c in self._columns), t)

    @cached_property
    def _columns(self) -> tuple[np.ndarray, ...]:
        """The coefficients of each power, (n_seg, n) each, contiguous (faster gathers)."""
        return tuple(np.ascontiguousarray(self.coeffs[:, j]) for j in range(4))

    def __call__(self, s, order: int = 0, side: str = "right") -> np.ndarray:
        """``q(s)`` (order 0), ``q'(s)`` (1) or ``q''(s)`` (2), shape ``(K, n)``."""
        if order not in (0, 1, 2):
            raise ProblemError(f"order: must be 0, 1 or 2, got {order!r}")
        return self.evaluate(s, side=side)[order]


class PolynomialPath(PiecewiseCubicPath):
    """A C1 piecewise-polynomial joint path of any degree; the interface of
    :class:`PiecewiseCubicPath` (``knots``, ``points``, ``evaluate``,
    ``__call__``, ``n_dof``, ``n_segments``, ``segment_index``).

    Attributes
    ----------
    coeffs : array, shape (n_c - 1, d + 1, n)
        Coefficients per piece in ascending powers of ``t = s - knots[i]``.
    """

    @property
    def degree(self) -> int:
        return self.coeffs.shape[1] - 1

    def evaluate(self, s, segment=None, side: str = "right"):
        """q(s), q'(s), q''(s), each (K, n); see :meth:`PiecewiseCubicPath.evaluate`."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if np.any(s < -1e-12) or np.any(s > 1 + 1e-12) or np.isnan(s).any():
            raise ProblemError(f"s: path parameter must lie in [0, 1], got {s.min()}..{s.max()}")
        seg = self.segment_index(s, side) if segment is None else np.asarray(segment)
        t = (s - self.knots[seg])[:, None]
        c = self.coeffs[seg]  # (K, d + 1, n)
        d = c.shape[1] - 1
        q = c[:, d].copy()
        for j in range(d - 1, -1, -1):
            q = q * t + c[:, j]
        dq = d * c[:, d]
        for j in range(d - 1, 0, -1):
            dq = dq * t + j * c[:, j]
        ddq = d * (d - 1) * c[:, d] if d >= 2 else np.zeros_like(q)
        for j in range(d - 1, 1, -1):
            ddq = ddq * t + j * (j - 1) * c[:, j]
        return q, dq, ddq


def cubic_derivatives(c0, c1, c2, c3, t):
    """``q, q', q''`` of ``q(t) = c0 + c1 t + c2 t^2 + c3 t^3``: coefficients (K, n), t (K, 1)."""
    q = c0 + t * (c1 + t * (c2 + t * c3))
    dq = c1 + t * (2 * c2 + 3 * t * c3)
    ddq = 2 * c2 + 6 * t * c3
    return q, dq, ddq


def hermite_coefficients(P0, P1, r0, r1, h=1.0) -> np.ndarray:
    """Cubic coefficients of Hermite segments (eq. 5-6) in the local variable ``t = s - s_i``.

    Parameters
    ----------
    P0, P1 : arrays (B, n)
        End points of each segment (rad).
    r0, r1 : arrays (B, n)
        Tangents dq/ds at the two ends (rad per unit s).
    h : float or array (B, 1)
        Segment lengths in s.

    Returns
    -------
    array (B, 4, n)
        ``q(s_i + t) = sum_j c[:, j] t^j``.
    """
    return np.stack([P0, r0, (-3 * P0 - 2 * h * r0 + 3 * P1 - h * r1) / h**2,
                     (2 * P0 + h * r0 - 2 * P1 + h * r1) / h**3], axis=1)


class HermitePath(PiecewiseCubicPath):
    """The paper's cubic Hermite path (eq. 5-7) through ``points`` in the given order.

    Tangents: ``r_i = (Q_{i+1} - Q_i) / (2 h_i) + (Q_i - Q_{i-1}) / (2 h_{i-1})`` at interior
    points and one-sided differences at the ends, with ``h_i = s_{i+1} - s_i``. The path is C1:
    q' is continuous at knots, q'' is not.

    Parameters
    ----------
    points : array, shape (n_c, n)
        Joint positions (rad), in visiting order; consecutive points must differ.
    knots : array, shape (n_c,), optional
        Default uniform, ``s_i = i / (n_c - 1)`` as in the paper.
    """

    def __init__(self, points, knots=None):
        Q = _check_points(points)
        s = _check_knots(knots, Q.shape[0])
        h = np.diff(s)[:, None]
        slope = np.diff(Q, axis=0) / h
        r = np.empty_like(Q)
        r[0] = slope[0]
        r[-1] = slope[-1]
        r[1:-1] = 0.5 * (slope[1:] + slope[:-1])
        coeffs = hermite_coefficients(Q[:-1], Q[1:], r[:-1], r[1:], h)
        super().__init__(knots=s, points=Q, coeffs=coeffs)
        object.__setattr__(self, "tangents", r)


class CubicSplinePath(PiecewiseCubicPath):
    """C2 cubic spline through ``points`` (scipy ``CubicSpline``, not-a-knot ends by default).

    Same interface and knots as :class:`HermitePath`; q'' is continuous, so the side taken at a
    knot does not matter (up to rounding).
    """

    def __init__(self, points, knots=None, bc_type="not-a-knot"):
        Q = _check_points(points)
        s = _check_knots(knots, Q.shape[0])
        if Q.shape[0] < 3 and bc_type == "not-a-knot":
            bc_type = "natural"
        from scipy.interpolate import CubicSpline  # imported here: ~80 ms, rarely used

        spline = CubicSpline(s, Q, bc_type=bc_type)
        coeffs = np.transpose(spline.c[::-1], (1, 0, 2))  # (n_seg, 4, n), ascending powers
        super().__init__(knots=s, points=Q, coeffs=np.ascontiguousarray(coeffs))


PATH_KINDS = {"hermite": HermitePath, "cubic": CubicSplinePath}


def make_path(points, kind: str = "hermite", knots=None) -> PiecewiseCubicPath:
    """Build a path of ``kind`` ("hermite", the paper's, or "cubic", C2) through ``points``."""
    if kind not in PATH_KINDS:
        raise ProblemError(f"path: unknown kind {kind!r}; choose one of {sorted(PATH_KINDS)}")
    return PATH_KINDS[kind](points, knots=knots)
