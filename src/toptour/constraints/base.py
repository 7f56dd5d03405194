"""Constraints as objects: each declares its order and produces its rows from the path data.

With ``a = sdot^2`` and ``b = sddot`` along a path q(s) (``qd = q' sdot``,
``qdd = q' b + q'' a``), a limit falls in one of four orders:

=====  ==========================================  =========================================
order  what it bounds                              how the inner program uses it
=====  ==========================================  =========================================
0      the path alone (joint position along q(s))  checked on the path: a path that leaves
                                                   the limits is infeasible for every timing
1      ``a`` alone: ``A(s) a <= hi(s)``            merged with the other first-order limits
       (joint speed, tool speed)                   into one bound per point (the MVC)
2      rows in (a, b): ``lo <= A a + B b <= hi``   one canonical row per evaluation point
       (torque, joint acceleration)
3      jerk, torque rate (involve b')              not linear in (a, b); sequential methods
=====  ==========================================  =========================================

A new limit is one subclass of :class:`Constraint`: its ``order``, ``family``, ``rows`` (orders
1 and 2) or ``path_violation`` (order 0), and optionally ``toppra_constraint`` for the
independent cross-check. Every inner solver and every diagnostic reads the rows through
:class:`RowSet`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import SolverError

PATH_ONLY, FIRST_ORDER, SECOND_ORDER, THIRD_ORDER = 0, 1, 2, 3


@dataclass(frozen=True, eq=False)
class PathData:
    """Path quantities at ``E`` evaluation points, each computed once, on demand.

    Parameters
    ----------
    path : PiecewiseCubicPath
    robot : Robot
    s : array (E,)
        Path parameter of each evaluation point.
    segment : int array (E,)
        Segment each point is evaluated on (one-sided values at knots).
    """

    path: object
    robot: object
    s: np.ndarray
    segment: np.ndarray

    @cached_property
    def _derivatives(self):
        return self.path.evaluate(self.s, segment=self.segment)

    @property
    def q(self) -> np.ndarray:
        """q(s) (rad), shape (E, n)."""
        return self._derivatives[0]

    @property
    def dq(self) -> np.ndarray:
        """q'(s) = dq/ds (rad per unit s), shape (E, n)."""
        return self._derivatives[1]

    @property
    def ddq(self) -> np.ndarray:
        """q''(s), shape (E, n)."""
        return self._derivatives[2]

    @cached_property
    def dynamics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``m, c, g`` of ``tau = m b + c a + g`` (N·m), each (E, n)."""
        return self.robot.path_dynamics(self.q, self.dq, self.ddq)

    @cached_property
    def tool_dq(self) -> np.ndarray:
        """``J(q) q'`` (m per unit s), shape (E, d): tool velocity = ``tool_dq * sdot``."""
        return self.robot.tool_velocity(self.q, self.dq)

    @property
    def n_points(self) -> int:
        return int(np.asarray(self.s).size)


@dataclass(frozen=True, eq=False)
class RowSet:
    """Canonical constraint rows at ``E`` evaluation points: ``lo <= A a + B b <= hi``.

    Attributes
    ----------
    A, B, lo, hi : arrays, shape (E, R)
        Coefficients of a = sdot^2 (units of the row per (1/s^2)), of b = sddot, and bounds.
        ``lo``/``hi`` may be ``-inf``/``inf`` (a one-sided row).
    offset : array, shape (E, R)
        What was moved into the bounds: the physical quantity is ``A a + B b + offset``
        (``g`` for torque rows, 0 otherwise).
    squared : bool array, shape (R,)
        Rows whose physical quantity is the square root of the row value (velocity, tool speed).
    names : tuple of str, length R
        ``"torque[0]"``, ``"velocity[1]"``, ``"tool_speed"``, ...
    families : tuple of str, length R
    orders : int array, shape (R,)
        The order of the constraint each row comes from (1 or 2).
    """

    A: np.ndarray
    B: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    offset: np.ndarray
    squared: np.ndarray
    names: tuple[str, ...]
    families: tuple[str, ...]
    orders: np.ndarray

    @property
    def n_rows(self) -> int:
        return len(self.names)

    @classmethod
    def empty(cls, E: int) -> RowSet:
        z = np.zeros((E, 0))
        return cls(A=z, B=z, lo=z, hi=z, offset=z, squared=np.zeros(0, bool), names=(),
                   families=(), orders=np.zeros(0, int))

    @classmethod
    def concat(cls, parts: list[RowSet], E: int) -> RowSet:
        """Rows of several constraints side by side (axis 1)."""
        parts = [p for p in parts if p.n_rows]
        if not parts:
            return cls.empty(E)
        cat = np.concatenate
        return cls(A=cat([p.A for p in parts], axis=1), B=cat([p.B for p in parts], axis=1),
                   lo=cat([p.lo for p in parts], axis=1), hi=cat([p.hi for p in parts], axis=1),
                   offset=cat([p.offset for p in parts], axis=1),
                   squared=cat([p.squared for p in parts]),
                   names=sum((p.names for p in parts), ()),
                   families=sum((p.families for p in parts), ()),
                   orders=cat([p.orders for p in parts]))

    def stack(self, other: RowSet) -> RowSet:
        """These rows and ``other``'s (the same columns) at more evaluation points (axis 0)."""
        cat = np.concatenate
        return RowSet(A=cat([self.A, other.A]), B=cat([self.B, other.B]),
                      lo=cat([self.lo, other.lo]), hi=cat([self.hi, other.hi]),
                      offset=cat([self.offset, other.offset]), squared=self.squared,
                      names=self.names, families=self.families, orders=self.orders)

    def columns(self, mask) -> RowSet:
        """A subset of the limit columns (``mask`` over the last axis)."""
        mask = np.asarray(mask, dtype=bool)
        return RowSet(A=self.A[..., mask], B=self.B[..., mask], lo=self.lo[..., mask],
                      hi=self.hi[..., mask], offset=self.offset[..., mask],
                      squared=self.squared[mask],
                      names=tuple(n for n, m in zip(self.names, mask, strict=True) if m),
                      families=tuple(f for f, m in zip(self.families, mask, strict=True) if m),
                      orders=self.orders[mask])

    def take(self, index) -> RowSet:
        """The rows at a subset of the evaluation points (``index`` into the points axis, the
        second last: arrays may carry leading batch axes, :mod:`toptour.topp.batch`)."""
        return RowSet(A=self.A[..., index, :], B=self.B[..., index, :],
                      lo=self.lo[..., index, :], hi=self.hi[..., index, :],
                      offset=self.offset[..., index, :], squared=self.squared,
                      names=self.names, families=self.families, orders=self.orders)

    def batched(self, B: int) -> RowSet:
        """These rows, taken at ``B`` equal blocks of points, as arrays (B, E / B, R)."""
        shape = (B, self.A.shape[0] // B, self.A.shape[1])
        return RowSet(A=self.A.reshape(shape), B=self.B.reshape(shape),
                      lo=self.lo.reshape(shape), hi=self.hi.reshape(shape),
                      offset=self.offset.reshape(shape), squared=self.squared,
                      names=self.names, families=self.families, orders=self.orders)

    def ratios(self, a, b) -> np.ndarray:
        """Each row's use of its limit, shape (..., E, R): 1.0 is at the limit, > 1 violates it.

        For a two-sided row the ratio is taken against the bound on the side the value lies;
        for squared rows (speeds) it is the ratio of speeds, not of their squares.
        """
        a = np.asarray(a, dtype=float)[..., None]
        b = np.asarray(b, dtype=float)[..., None]
        value = self.A * a + self.B * b + self.offset
        hi = self.hi + self.offset
        lo = self.lo + self.offset
        with np.errstate(divide="ignore", invalid="ignore"):
            up = np.where(hi > 0, value / hi, np.where(value > hi, np.inf, 0.0))
            down = np.where(lo < 0, value / lo, np.where(value < lo, np.inf, 0.0))
        r = np.where(value >= 0, up, down)
        r = np.where(np.isnan(r), 0.0, r)
        return np.where(self.squared, np.sqrt(np.maximum(r, 0.0)), r)


def rowset_arrays(family: str, order: int, names, A, B, lo, hi, offset=None,
                  squared: bool = False) -> RowSet:
    """A :class:`RowSet` of one constraint from (E, R) arrays (each broadcastable to the
    shape of ``A``); columns whose bounds are infinite on both sides everywhere are dropped."""
    A = np.asarray(A, dtype=float)
    shape = A.shape
    lo = np.broadcast_to(np.asarray(lo, dtype=float), shape)
    hi = np.broadcast_to(np.asarray(hi, dtype=float), shape)
    keep = ~(np.isinf(lo).all(axis=0) & np.isinf(hi).all(axis=0))
    B = np.broadcast_to(np.asarray(B, dtype=float), shape)
    off = np.broadcast_to(0.0 if offset is None else np.asarray(offset, dtype=float), shape)
    if not keep.all():
        A, B, lo, hi, off = (x[:, keep] for x in (A, B, lo, hi, off))
        names = [nm for nm, k in zip(names, keep, strict=True) if k]
    R = len(names)
    # broadcast (read-only) views: Limits.rows concatenates the constraints' rows into new
    # arrays anyway
    return RowSet(A=A, B=B, lo=lo, hi=hi, offset=off, squared=np.full(R, squared),
                  names=tuple(names), families=(family,) * R, orders=np.full(R, order))


def rowset(family: str, order: int, E: int, names, A, B, lo, hi, offset=None,
           squared: bool = False) -> RowSet:
    """A :class:`RowSet` of one constraint at ``E`` points from per-row columns.

    ``A``, ``B``, ``lo``, ``hi``, ``offset``: one entry per row, each an (E,) array or a scalar.
    Rows whose bounds are infinite on both sides everywhere are dropped.
    """
    keep = [j for j in range(len(names))
            if not (np.all(np.isinf(lo[j])) and np.all(np.isinf(hi[j])))]
    if not keep:
        return RowSet.empty(E)

    def stack(cols):
        return np.column_stack([np.broadcast_to(np.asarray(cols[j], float), (E,))
                                for j in keep])

    return RowSet(A=stack(A), B=stack(B), lo=stack(lo), hi=stack(hi),
                  offset=stack(offset) if offset is not None else np.zeros((E, len(keep))),
                  squared=np.full(len(keep), squared), names=tuple(names[j] for j in keep),
                  families=(family,) * len(keep), orders=np.full(len(keep), order))


class Constraint(ABC):
    """One limit of the robot along the path. Subclasses set ``family`` and ``order``.

    Attributes
    ----------
    family : str
        Name of the limit family (``"torque"``, ``"velocity"``, ...), unique in a problem.
    order : int
        :data:`PATH_ONLY`, :data:`FIRST_ORDER`, :data:`SECOND_ORDER` or :data:`THIRD_ORDER`.
    unit : str
        Unit of the limited quantity (for messages and reports).
    """

    family: str = ""
    order: int = SECOND_ORDER
    unit: str = ""

    @property
    def active(self) -> bool:
        """Whether any bound is finite (an all-infinite limit constrains nothing)."""
        return True

    def rows(self, data: PathData) -> RowSet:
        """Canonical rows ``lo <= A a + B b <= hi`` at ``data``'s points (orders 1 and 2)."""
        raise NotImplementedError(f"{type(self).__name__} has no (a, b) rows")

    def path_violation(self, path) -> str | None:
        """For path-only constraints: a message naming the first violation, or None."""
        return None

    def tightened(self, margin: float) -> Constraint:
        """The same limit pulled in by the fraction ``margin`` (0: unchanged). The default
        keeps the constraint as it is (a subclass that can be tightened says how)."""
        return self

    def toppra_constraint(self, robot, ta, kind):
        """The same limit as a toppra constraint (``ta`` is the toppra module; ``kind`` its
        discretization type), built from the robot itself for an independent cross-check."""
        raise SolverError(f"method='toppra': toppra has no counterpart of the "
                          f"{self.family!r} limit")

    @abstractmethod
    def describe(self) -> dict:
        """Plain-python description (for result files and problem keys)."""


__all__ = ["Constraint", "FIRST_ORDER", "PATH_ONLY", "PathData", "RowSet", "SECOND_ORDER",
           "THIRD_ORDER", "rowset", "rowset_arrays"]
