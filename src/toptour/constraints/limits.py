"""The limits toptour knows, one class each, and :class:`Limits`, the set a problem has.

================  =====  ========================  =======  ==========================
class             order  A                         B        bounds
================  =====  ========================  =======  ==========================
TorqueLimit       2      c = M q'' + C(q, q') q'   m = M q'  tau_lo - g .. tau_hi - g
VelocityLimit     1      q'^2                      0        <= qd_hi^2 (q' >= 0) or
                                                            qd_lo^2 (q' < 0)
AccelerationLimit 2      q''                       q'       qdd_lo .. qdd_hi
ToolSpeedLimit    1      |J(q) q'|^2               0        <= v_max^2
PositionLimit     0      (the path itself)                  q_lo <= q(s) <= q_hi
================  =====  ========================  =======  ==========================

``m, c, g`` come from the robot's inverse dynamics (:meth:`toptour.model.Robot.path_dynamics`).
Units: N·m, rad/s, rad/s^2, m/s, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_float_array, as_positive_float
from ..errors import ProblemError
from .base import (
    FIRST_ORDER,
    PATH_ONLY,
    SECOND_ORDER,
    Constraint,
    PathData,
    RowSet,
    rowset_arrays,
)

_BIG = 1e12  # stands for an infinite bound in toppra's solvers


def parse_bounds(name: str, value, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Parse a limit: scalar or ``(n,)`` for symmetric ``[-v, v]``, ``(2, n)`` for [lower; upper].

    ``inf`` means no limit on that side; ``None`` no limit at all.
    """
    if value is None:
        return None
    arr = as_float_array(name, value, allow_inf=True)
    if arr.ndim == 0 or arr.shape == (n,):
        v = np.broadcast_to(arr, (n,)).astype(float)
        bad = np.flatnonzero(v <= 0)
        if bad.size:
            j = int(bad[0])
            raise ProblemError(f"{name}[{j}]: a symmetric limit must be > 0, got {v[j]}")
        return -v, v.copy()
    if arr.shape == (2, n):
        lo, hi = arr[0].copy(), arr[1].copy()
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            j = int(bad[0])
            raise ProblemError(
                f"{name}[:, {j}]: lower limit {lo[j]} must be below upper limit {hi[j]}")
        return lo, hi
    raise ProblemError(
        f"{name}: expected a scalar, shape ({n},) or shape (2, {n}) (lower; upper), "
        f"got shape {arr.shape}")


def _clip(x):
    return np.clip(x, -_BIG, _BIG)


@dataclass(frozen=True, eq=False)
class _JointBounds(Constraint):
    """A per-joint two-sided limit ``lower[j] <= quantity_j <= upper[j]``."""

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self):  # subclasses check their own bounds here
        pass

    @property
    def n_dof(self) -> int:
        return self.lower.size

    @property
    def active(self) -> bool:
        return bool(np.isfinite(self.lower).any() or np.isfinite(self.upper).any())

    def names(self) -> list[str]:
        return [f"{self.family}[{j}]" for j in range(self.n_dof)]

    def tightened(self, margin: float):
        """Two-sided bounds shrunk about their middle by the fraction ``margin``."""
        if margin == 0:
            return self
        lo, hi = self.lower, self.upper
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        with np.errstate(invalid="ignore"):
            return type(self)(np.where(np.isfinite(lo), mid - (1 - margin) * half, lo),
                              np.where(np.isfinite(hi), mid + (1 - margin) * half, hi))

    def describe(self) -> dict:
        return {"family": self.family, "lower": self.lower.tolist(),
                "upper": self.upper.tolist()}


class TorqueLimit(_JointBounds):
    """Joint torque bounds ``lower <= tau <= upper`` (N·m), asymmetric allowed."""

    family, order, unit = "torque", SECOND_ORDER, "N·m"

    def rows(self, data: PathData) -> RowSet:
        m, c, g = data.dynamics
        return rowset_arrays(self.family, self.order, self.names(), c, m, self.lower - g,
                             self.upper - g, offset=g)

    def toppra_constraint(self, robot, ta, kind):
        def inv_dyn(q, qd, qdd):
            return robot.inverse_dynamics(q, qd, qdd)

        return ta.constraint.JointTorqueConstraint(
            inv_dyn, np.column_stack([_clip(self.lower), _clip(self.upper)]),
            np.zeros(self.n_dof), discretization_scheme=kind)


class VelocityLimit(_JointBounds):
    """Joint speed bounds ``lower <= qd <= upper`` (rad/s), ``lower < 0 < upper``.

    Along a path ``qd_j = q'_j sdot`` with ``sdot >= 0``, so the bound that applies is the upper
    one where ``q'_j >= 0`` and the lower one where ``q'_j < 0``: the row is
    ``q'_j^2 a <= upper_j^2`` or ``lower_j^2``, first order and exact for asymmetric limits.
    """

    family, order, unit = "velocity", FIRST_ORDER, "rad/s"

    def __post_init__(self):
        bad = np.flatnonzero(~((self.lower < 0) & (self.upper > 0)))
        if bad.size:
            j = int(bad[0])
            raise ProblemError(
                f"velocity_limit[:, {j}]: a joint speed limit must allow both directions "
                f"(lower < 0 < upper), got [{self.lower[j]}, {self.upper[j]}]")

    @property
    def symmetric(self) -> bool:
        return bool(np.array_equal(-self.lower, self.upper))

    def tightened(self, margin: float):
        """Both speeds scaled by ``1 - margin`` (the bound stays about zero)."""
        return self if margin == 0 else VelocityLimit(self.lower * (1 - margin),
                                                      self.upper * (1 - margin))

    def rows(self, data: PathData) -> RowSet:
        dq = data.dq
        hi = np.where(dq >= 0, self.upper**2, self.lower**2)
        return rowset_arrays(self.family, self.order, self.names(), dq**2, 0.0, -np.inf, hi,
                             squared=True)

    def toppra_constraint(self, robot, ta, kind):
        return ta.constraint.JointVelocityConstraint(
            np.column_stack([_clip(self.lower), _clip(self.upper)]))


class AccelerationLimit(_JointBounds):
    """Joint acceleration bounds ``lower <= qdd <= upper`` (rad/s^2)."""

    family, order, unit = "acceleration", SECOND_ORDER, "rad/s^2"

    def rows(self, data: PathData) -> RowSet:
        return rowset_arrays(self.family, self.order, self.names(), data.ddq, data.dq,
                             self.lower, self.upper)

    def toppra_constraint(self, robot, ta, kind):
        return ta.constraint.JointAccelerationConstraint(
            np.column_stack([_clip(self.lower), _clip(self.upper)]),
            discretization_scheme=kind)


@dataclass(frozen=True, eq=False)
class ToolSpeedLimit(Constraint):
    """Bound on the tool's linear speed ``|J(q) qd| <= v_max`` (m/s)."""

    v_max: float
    family, order, unit = "tool_speed", FIRST_ORDER, "m/s"

    @property
    def active(self) -> bool:
        return bool(np.isfinite(self.v_max))

    def rows(self, data: PathData) -> RowSet:
        f2 = np.sum(data.tool_dq**2, axis=1)[:, None]
        return rowset_arrays(self.family, self.order, [self.family], f2, 0.0, -np.inf,
                             self.v_max**2, squared=True)

    def describe(self) -> dict:
        return {"family": self.family, "v_max": float(self.v_max)}

    def tightened(self, margin: float):
        return self if margin == 0 else ToolSpeedLimit(self.v_max * (1 - margin))

    def toppra_constraint(self, robot, ta, kind):
        vmax, n = self.v_max, robot.n_dof

        class ToolSpeed(ta.constraint.LinearConstraint):
            """x = sdot^2 <= v_max^2 / |J(q) q'|^2, from the robot's Jacobian."""

            def __init__(self):
                super().__init__()
                self.dof = n

            def compute_constraint_params(self, path, gridpoints):
                q = path(gridpoints, 0)
                dq = path(gridpoints, 1)
                f2 = np.sum(robot.tool_velocity(q, dq) ** 2, axis=1)
                with np.errstate(divide="ignore"):
                    xmax = np.where(f2 > 0, vmax**2 / np.where(f2 > 0, f2, 1.0), _BIG)
                xbound = np.column_stack([np.zeros_like(xmax), np.minimum(xmax, _BIG)])
                return None, None, None, None, None, None, xbound

        return ToolSpeed()


class PositionLimit(_JointBounds):
    """Joint position bounds along the whole path, ``lower <= q(s) <= upper`` (rad or m).

    Path-only: it does not involve the timing. Checked exactly on a piecewise-polynomial path
    (the extrema of each segment are at its ends or where ``q'_j = 0``: the real roots of the
    derivative, from its companion matrix).
    """

    family, order, unit = "position", PATH_ONLY, "rad"

    def path_violation(self, path) -> str | None:
        c = np.asarray(path.coeffs)  # (S, d + 1, n): q = sum_j c_j t^j on each segment
        h = np.diff(path.knots)
        if c.shape[1] == 4 and _cubic_inside(c, h, self.lower, self.upper):
            return None  # the Bernstein control points are inside: so is every segment
        t = np.concatenate([np.zeros((1,) + c[:, 0].shape),
                            np.broadcast_to(h[:, None], c[:, 0].shape)[None],
                            _stationary_points(c, h)])  # (m, S, n) candidate t
        q = np.zeros_like(t)
        for j in range(c.shape[1] - 1, -1, -1):  # Horner at every candidate
            q = q * t + c[None, :, j]
        scale = 1e-9 * (1.0 + np.abs(path.points).max())
        for side, bound, sign in (("upper", self.upper, 1.0), ("lower", self.lower, -1.0)):
            excess = sign * (q - bound[None, None, :])  # > 0 violates
            if not np.any(excess > scale):
                continue
            i, k, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
            s = path.knots[k] + t[i, k, j]
            return (f"infeasible: joint {j} leaves its position limit along the path: "
                    f"q[{j}] = {q[i, k, j]:.6g} rad at s = {s:.6g} (segment {k}) is "
                    f"{'above' if sign > 0 else 'below'} position_{side}[{j}] = "
                    f"{bound[j]:.6g} rad")
        return None


def _cubic_inside(c: np.ndarray, h: np.ndarray, lower, upper) -> bool:
    """Whether every cubic segment ``c`` (S, 4, n) on ``[0, h]`` surely stays within the
    bounds: each lies in the convex hull of its four Bernstein control points, so if those are
    inside (with the exact check's own allowance, 1e-9 of the path's size, taken as none here)
    no extremum can be outside. False says nothing: the exact check decides."""
    hh = h[:, None]
    b1 = c[:, 0] + c[:, 1] * hh / 3
    b2 = c[:, 0] + (2 * c[:, 1] + c[:, 2] * hh) * hh / 3
    b3 = c[:, 0] + (c[:, 1] + (c[:, 2] + c[:, 3] * hh) * hh) * hh
    pts = np.stack([c[:, 0], b1, b2, b3])
    return bool(np.all(pts <= upper) and np.all(pts >= lower))


def _stationary_points(c: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The real roots in (0, h) of each segment's q'_j (0 where there is none), (d - 1, S, n).

    ``c`` (S, d + 1, n) holds each segment's polynomial in ascending powers of t. The roots of
    the derivative are the eigenvalues of its companion matrix, batched over segments and
    joints: exact extrema of a polynomial path of any degree.
    """
    S, d1, n = c.shape
    d = d1 - 1
    if d < 2:
        return np.zeros((0, S, n))
    der = c[:, 1:] * np.arange(1, d1)[None, :, None]  # q' coefficients, ascending (S, d, n)
    der = np.moveaxis(der, 2, 1).reshape(S * n, d)  # (S n, d): degree d - 1
    lead = der[:, -1]
    roots = np.zeros((S * n, d - 1), dtype=complex)
    ok = np.abs(lead) > 1e-300
    if d == 2:  # q' linear
        with np.errstate(divide="ignore", invalid="ignore"):
            roots[:, 0] = np.where(ok, -der[:, 0] / np.where(ok, lead, 1.0), np.nan)
    elif d == 3 and ok.all():  # q' quadratic (every cubic path): the stable closed form
        a2, b1, c0 = lead, der[:, 1], der[:, 0]
        sq = np.sqrt((b1 * b1 - 4 * a2 * c0).astype(complex))
        qq = -0.5 * (b1 + np.where(b1 >= 0, 1.0, -1.0) * sq)
        roots[:, 0] = qq / a2
        with np.errstate(divide="ignore", invalid="ignore"):
            roots[:, 1] = np.where(qq != 0, c0 / np.where(qq != 0, qq, 1.0), roots[:, 0])
    else:
        comp = np.zeros((S * n, d - 1, d - 1))
        comp[:, 1:, :-1] = np.eye(d - 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            comp[:, :, -1] = -der[:, :-1] / np.where(ok, lead, 1.0)[:, None]
        roots[ok] = np.linalg.eigvals(comp[ok])
        # a q' of lower degree (leading coefficient 0): its own roots, by recursion
        low = ~ok
        if low.any():
            sub = np.moveaxis(c.reshape(S, d1, n), 2, 1).reshape(S * n, d1)[low][:, :-1]
            sub_roots = _stationary_points(sub[:, :, None], np.repeat(h, n)[low])[:, :, 0]
            roots[low, : sub_roots.shape[0]] = sub_roots.T
            roots[low, sub_roots.shape[0]:] = np.nan
    hh = np.repeat(h, n)[:, None]
    real = np.abs(roots.imag) <= 1e-9 * (1.0 + np.abs(roots.real))
    r = roots.real
    inside = real & np.isfinite(r) & (r > 0) & (r < hh)
    out = np.where(inside, r, 0.0)  # (S n, d - 1)
    return np.moveaxis(out.reshape(S, n, d - 1), 2, 0)


@dataclass(frozen=True, eq=False)
class Limits:
    """The constraints of one problem: one object per limit family.

    Attributes
    ----------
    n_dof : int
    constraints : tuple of Constraint
        Each with a distinct ``family``; inactive (all-infinite) limits are left out.
    """

    n_dof: int
    constraints: tuple = ()

    def __post_init__(self):
        fams = [c.family for c in self.constraints]
        dup = {f for f in fams if fams.count(f) > 1}
        if dup:
            raise ProblemError(f"limits: two constraints of the family {sorted(dup)[0]!r}")
        object.__setattr__(self, "constraints",
                           tuple(c for c in self.constraints if c.active))

    @classmethod
    def create(cls, n_dof: int, torque=None, velocity=None, acceleration=None,
               tool_speed=None, position=None, extra=()) -> Limits:
        """Build limits from user values.

        ``torque``, ``velocity``, ``acceleration``: a scalar or ``(n,)`` array for symmetric
        bounds, or a ``(2, n)`` array of [lower; upper] (N·m, rad/s, rad/s^2); ``inf`` for no
        limit. ``tool_speed``: a positive scalar (m/s). ``position``: ``(lower, upper)`` arrays
        (n,) of joint position bounds along the path (rad). ``extra``: further
        :class:`~toptour.constraints.Constraint` objects.
        """
        out: list[Constraint] = []
        for name, value, kind in (("torque_limit", torque, TorqueLimit),
                                  ("velocity_limit", velocity, VelocityLimit),
                                  ("acceleration_limit", acceleration, AccelerationLimit)):
            b = parse_bounds(name, value, n_dof)
            if b is not None:
                out.append(kind(*b))
        if tool_speed is not None:
            out.append(ToolSpeedLimit(as_positive_float("tool_speed_limit", tool_speed,
                                                        allow_inf=True)))
        if position is not None:
            lo = as_float_array("position_lower", position[0], shape=(n_dof,), allow_inf=True)
            hi = as_float_array("position_upper", position[1], shape=(n_dof,), allow_inf=True)
            out.append(PositionLimit(lo, hi))
        for c in extra:
            if not isinstance(c, Constraint):
                raise ProblemError(f"constraints: expected toptour Constraint objects, got "
                                   f"{type(c).__name__}")
            out.append(c)
        return cls(n_dof=n_dof, constraints=tuple(out))

    def get(self, family: str) -> Constraint | None:
        """The constraint of ``family``, or None."""
        for c in self.constraints:
            if c.family == family:
                return c
        return None

    def of_order(self, *orders: int) -> tuple:
        return tuple(c for c in self.constraints if c.order in orders)

    @property
    def families(self) -> tuple[str, ...]:
        return tuple(c.family for c in self.constraints)

    @property
    def timing_constraints(self) -> tuple:
        """Constraints that bound the motion along the path (orders 1 and 2)."""
        return self.of_order(FIRST_ORDER, SECOND_ORDER)

    @property
    def torque(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lower, upper) torque bounds (N·m), or None."""
        c = self.get("torque")
        return None if c is None else (c.lower, c.upper)

    @property
    def velocity(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(lower, upper) joint speed bounds (rad/s), or None."""
        c = self.get("velocity")
        return None if c is None else (c.lower, c.upper)

    @property
    def acceleration(self) -> tuple[np.ndarray, np.ndarray] | None:
        c = self.get("acceleration")
        return None if c is None else (c.lower, c.upper)

    @property
    def tool_speed(self) -> float | None:
        c = self.get("tool_speed")
        return None if c is None else c.v_max

    def rows(self, data: PathData) -> RowSet:
        """Canonical rows of every first- and second-order limit at ``data``'s points."""
        return RowSet.concat([c.rows(data) for c in self.timing_constraints], data.n_points)

    def path_violation(self, path) -> str | None:
        """The first path-only limit the path breaks (a message), or None."""
        for c in self.of_order(PATH_ONLY):
            msg = c.path_violation(path)
            if msg:
                return msg
        return None

    def describe(self) -> list[dict]:
        return [c.describe() for c in self.constraints]


__all__ = ["AccelerationLimit", "Limits", "PositionLimit", "TorqueLimit", "ToolSpeedLimit",
           "VelocityLimit", "parse_bounds"]
