"""The inner problem for one path: time-optimal motion along q(s) under the robot's limits.

:class:`TimingProblem` holds the data (path, robot, limits, boundary and knot speeds) and
discretizes it: :meth:`TimingProblem.discretize` returns a :class:`Discretization`, the arrays
every inner solver reads, with each constraint written as a linear function of the grid values
``a_k = sdot(s_k)^2`` (``b_k = (a_{k+1} - a_k) / (2 ds_k)`` is constant on each interval, so
``a`` is linear in s on each interval).

Discretization schemes (where the constraints hold):

``"hull"`` (default)
    ``"endpoints"`` plus one row per interval and limit that bounds the limit's use *between*
    the ends: on an interval, each row's value v(u) (u in [0, 1]) is smooth; its quadratic
    interpolant through u = 0, 1/2, 1 has Bernstein coefficients
    ``v(0), 2 v(1/2) - (v(0) + v(1)) / 2, v(1)``, and a quadratic lies within the convex hull of
    its Bernstein coefficients, so bounding all three bounds the interpolant on the whole
    interval (the remainder is O(ds^3)). Every term is linear in (a_k, a_{k+1}), so this stays a
    convex program. Measured on the paper's paths at N = 200: worst torque use on a dense
    resampling 1.0001 of the limit, against 1.006-1.024 for ``"endpoints"`` alone, for a
    traversal time longer by about 0.05%.
``"endpoints"``
    Each interval's constraints at both of its ends, with b of that interval and the path
    evaluated on that interval's own segment (one-sided q'' at knots). At a Hermite knot the two
    adjacent intervals see their own q'', so the limits hold on both sides of every knot; between
    grid points a limit can be exceeded by the curvature of the row along the interval.
``"interpolation"``
    toppra's Interpolation scheme: both ends of each interval, with single-valued path data per
    grid point (the right-hand segment at a knot, as a path wrapped for toppra gives).
``"collocation"``
    toppra's Collocation: the left end of each interval, ``(a_k, b_k)`` at ``s_k``.
``"midpoint"``
    The interval midpoint, with ``a = (a_k + a_{k+1}) / 2`` and ``b_k``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validate import as_choice, as_float_array, as_positive_float
from .constraints import Limits, RowSet, build_rows
from .errors import ProblemError
from .path import Grid, PiecewiseCubicPath, make_grid
from .robots.base import Robot

SCHEMES = ("hull", "endpoints", "interpolation", "collocation", "midpoint")

#: below this tool-speed factor |J q'| (m per unit s) a prescribed non-zero speed is infeasible
_TINY_TOOL_FACTOR = 1e-12


@dataclass(frozen=True, eq=False)
class Discretization:
    """The arrays an inner solver reads for one path, grid and scheme.

    Every constraint row ``e`` belongs to one interval ``k = interval[e]`` and reads
    ``lo[e] <= P[e] a_k + Q[e] a_{k+1} <= hi[e]`` (per limit column), with
    ``a_k = sdot(s_k)^2``. A row evaluated at a point where ``a = alpha a_k + (1 - alpha)
    a_{k+1}`` and ``b = b_k`` has ``P = alpha A - B / (2 ds_k)`` and
    ``Q = (1 - alpha) A + B / (2 ds_k)`` in terms of the canonical ``A a + B b``.

    Attributes
    ----------
    timing : TimingProblem
    grid : Grid
    scheme : str
    interval : int array (E,)
    P, Q, lo, hi : arrays (E, R)
        ``lo``/``hi`` may be infinite (a one-sided limit); the infinite pattern is the same in
        every row.
    names, families : tuple of str (R,)
        Limit column names (``"torque[0]"``, ...) and families.
    fixed_index, fixed_value : arrays (F,)
        Grid points whose ``a`` is prescribed (boundary and knot speeds), in 1/s^2.
    infeasible : str or None
        Set when the data alone prove infeasibility (e.g. a non-zero speed prescribed where
        the tool cannot move along the path); solvers then return status "infeasible".
    bound_interval, bound_P, bound_Q, bound_hi : arrays (E1,)
        The first-order limits (joint speed, tool speed), merged: each is an upper bound on
        ``a`` alone, ``a <= v^2 / A``, so all of them at one point reduce to one bound, the
        maximum-velocity curve ``MVC = min over limits of v^2 / A``. Rows
        ``bound_P a_k + bound_Q a_{k+1} <= bound_hi`` (k = ``bound_interval``): one per grid
        point (``a_k <= MVC(s_k)``, the smaller one-sided value at a knot) and, for the
        "hull" and "midpoint" schemes, one per interval midpoint
        (``(a_k + a_{k+1}) / 2 <= MVC(s_mid)``). Where no limit applies the bound is 1e30.
    """

    timing: TimingProblem
    grid: Grid
    scheme: str
    interval: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    names: tuple[str, ...]
    families: tuple[str, ...]
    fixed_index: np.ndarray
    fixed_value: np.ndarray
    infeasible: str | None = None
    bound_interval: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    bound_P: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_Q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fixed_names: tuple[str, ...] = ()

    @property
    def n_intervals(self) -> int:
        return self.grid.n_intervals

    def explain_fixed(self) -> str | None:
        """Name a prescribed speed that the limits next to it rule out, if there is one.

        A cheap, local and exact test, run after an infeasible solve: for each interval
        beside a prescribed ``a``, is there any ``a`` at the interval's other end (>= 0, or
        its own prescribed value) that satisfies every row of the interval? Infeasibility that
        only shows over several intervals is not named (returns None).
        """
        N = self.n_intervals
        fixed = np.full(N + 1, np.nan)
        fixed[self.fixed_index] = self.fixed_value
        name = dict(zip(self.fixed_index.tolist(), self.fixed_names, strict=False))
        fin_lo = np.isfinite(self.lo[0]) if self.lo.size else np.zeros(0, bool)
        fin_hi = np.isfinite(self.hi[0]) if self.hi.size else np.zeros(0, bool)
        for g in self.fixed_index.tolist():
            for k in (g - 1, g):
                if not 0 <= k < N:
                    continue
                rows = self.interval == k
                P = np.concatenate([self.P[rows][:, fin_hi].ravel(),
                                    -self.P[rows][:, fin_lo].ravel(),
                                    self.bound_P[self.bound_interval == k]])
                Q = np.concatenate([self.Q[rows][:, fin_hi].ravel(),
                                    -self.Q[rows][:, fin_lo].ravel(),
                                    self.bound_Q[self.bound_interval == k]])
                H = np.concatenate([self.hi[rows][:, fin_hi].ravel(),
                                    -self.lo[rows][:, fin_lo].ravel(),
                                    self.bound_hi[self.bound_interval == k]])
                # rows read P a_k + Q a_{k+1} <= H; one end is prescribed (a = fixed[g])
                if g == k:
                    coef_fixed, coef_free, other = P, Q, k + 1
                else:
                    coef_fixed, coef_free, other = Q, P, k
                rhs = H - coef_fixed * fixed[g]
                scale = np.maximum(np.abs(H), 1e-12)
                lo_x, hi_x = 0.0, np.inf
                if not np.isnan(fixed[other]):
                    lo_x = hi_x = fixed[other]
                pos, neg = coef_free > 0, coef_free < 0
                zero = ~(pos | neg)
                if np.any(rhs[zero] < -1e-9 * scale[zero]):
                    return self._named(name[g], g)
                if pos.any():
                    hi_x = min(hi_x, float(np.min(rhs[pos] / coef_free[pos])))
                if neg.any():
                    lo_x = max(lo_x, float(np.max(rhs[neg] / coef_free[neg])))
                if lo_x > hi_x * (1 + 1e-9) + 1e-12:
                    return self._named(name[g], g)
        return None

    def _named(self, name: str, g: int) -> str:
        speed = np.sqrt(self.fixed_value[list(self.fixed_index).index(g)]) * float(
            self.timing.tool_speed_factor(self.grid.s[[g]])[0])
        return (f"infeasible: {name} = {speed:.6g} m/s cannot be met: no motion on the "
                f"neighbouring grid interval respects the limits at that speed")

    def structure_key(self) -> tuple:
        """What the cone program's sparsity depends on (not the order's values)."""
        R = self.P.shape[1]
        return (self.grid.s.tobytes(), self.interval.tobytes(),
                np.isfinite(self.lo[0]).tobytes() if R else b"",
                np.isfinite(self.hi[0]).tobytes() if R else b"",
                self.fixed_index.tobytes(), self.bound_interval.tobytes(),
                self.bound_P.tobytes(), self.bound_Q.tobytes())


#: stands for "no first-order limit here" in a merged bound row (keeps the sparsity fixed)
_NO_BOUND = 1e30


def _speed_bounds(rows: RowSet) -> np.ndarray:
    """MVC at each evaluation point: min over the (first-order) columns of ``hi / A`` (E,)."""
    A, hi = rows.A, rows.hi
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = np.where(A > 0, hi / np.where(A > 0, A, 1.0), np.inf)
    return lim.min(axis=1) if lim.shape[1] else np.full(rows.A.shape[0], np.inf)


def _merged_bounds(grid: Grid, interval, alpha, mvc):
    """Bound rows (interval, P, Q, hi) from MVC values at points of known alpha.

    Every first-order row at a grid point (alpha 1 or 0) bounds ``a_k`` alone, and at an
    interval midpoint (alpha 1/2) bounds ``(a_k + a_{k+1}) / 2`` alone, so the rows at one
    point merge exactly into their minimum.
    """
    N = grid.n_intervals
    left = alpha == 1.0
    right = alpha == 0.0
    mid = alpha == 0.5
    parts = []
    if left.any() or right.any():
        at_grid = np.full(N + 1, np.inf)
        np.minimum.at(at_grid, interval[left], mvc[left])
        np.minimum.at(at_grid, interval[right] + 1, mvc[right])
        k = np.arange(N + 1)
        last = k == N
        parts.append((np.minimum(k, N - 1), np.where(last, 0.0, 1.0),
                      np.where(last, 1.0, 0.0), at_grid))
    if mid.any():
        at_mid = np.full(N, np.inf)
        np.minimum.at(at_mid, interval[mid], mvc[mid])
        parts.append((np.arange(N), np.full(N, 0.5), np.full(N, 0.5), at_mid))
    return parts


def _bernstein_middle(P, Q, Pm, Qm):
    """The middle Bernstein coefficient ``2 v(1/2) - (v(0) + v(1)) / 2`` of each interval's
    row values, as (P, Q) pairs: ``P, Q`` hold the interval ends interleaved (rows 2k, 2k+1),
    ``Pm, Qm`` the midpoints (N, R)."""
    return 2 * Pm - 0.5 * (P[0::2] + P[1::2]), 2 * Qm - 0.5 * (Q[0::2] + Q[1::2])


def _pairs(rows: RowSet, alpha, inv2ds):
    """(P, Q) of canonical rows evaluated where a = alpha a_k + (1 - alpha) a_{k+1}."""
    al = np.asarray(alpha, dtype=float)[:, None]
    inv = inv2ds[:, None]
    return al * rows.A - rows.B * inv, (1 - al) * rows.A + rows.B * inv


@dataclass(frozen=True, eq=False)
class TimingProblem:
    """Minimum-time motion along one joint path.

    Parameters
    ----------
    path : PiecewiseCubicPath
        The joint path q(s), s in [0, 1], through the ordered points.
    robot : Robot
    limits : Limits
    boundary_speed : (float, float)
        Tool speed (m/s) at s = 0 and s = 1; (0, 0) is rest to rest.
    knot_speed : None, float or array (n_c - 2,)
        Prescribed tool speed (m/s) at each interior knot (the paper's 2 m/s); None leaves
        the speed at the knots free.
    """

    path: PiecewiseCubicPath
    robot: Robot
    limits: Limits
    boundary_speed: tuple[float, float] = (0.0, 0.0)
    knot_speed: np.ndarray | None = None

    def __post_init__(self):
        n = self.path.n_dof
        if self.robot.n_dof != n:
            raise ProblemError(
                f"points: robot has {self.robot.n_dof} joints but the points have {n} columns")
        if self.limits.n_dof != n:
            raise ProblemError(f"limits: built for {self.limits.n_dof} joints, robot has {n}")
        bs = as_float_array("boundary_speed", self.boundary_speed, shape=(2,))
        for i, v in enumerate(bs):
            as_positive_float(f"boundary_speed[{i}]", v, allow_zero=True)
        object.__setattr__(self, "boundary_speed", (float(bs[0]), float(bs[1])))
        if self.knot_speed is not None:
            n_int = self.path.knots.size - 2
            ks = as_float_array("knot_speed", self.knot_speed)
            if ks.ndim == 0:
                ks = np.full(n_int, float(ks))
            if ks.shape != (n_int,):
                raise ProblemError(
                    f"knot_speed: expected a scalar or shape ({n_int},) for the interior "
                    f"points, got shape {ks.shape}")
            bad = np.flatnonzero(ks < 0)
            if bad.size:
                raise ProblemError(f"knot_speed[{bad[0]}]: must be >= 0, got {ks[bad[0]]}")
            object.__setattr__(self, "knot_speed", ks)

    # -- path data --------------------------------------------------------------------------
    def path_data(self, s, segment):
        """q, q', q'' and m, c, g at ``s`` on ``segment``; each (E, n)."""
        q, dq, ddq = self.path.evaluate(s, segment=segment)
        m, c, g = self.robot.path_dynamics(q, dq, ddq)
        return q, dq, ddq, m, c, g

    def rows_at(self, s, segment) -> RowSet:
        """Canonical constraint rows at path points ``s`` evaluated on ``segment``."""
        q, dq, ddq, m, c, g = self.path_data(s, segment)
        tool = None
        if self.limits.needs_tool_jacobian:
            tool = np.einsum("kdn,kn->kd", self.robot.jacobian(q), dq)
        return build_rows(self.limits, dq, ddq, m, c, g, tool)

    def tool_speed_factor(self, s, segment=None) -> np.ndarray:
        """``|J(q(s)) q'(s)|`` (m per unit s), shape (K,): tool speed = factor * sdot."""
        q, dq, _ = self.path.evaluate(s, segment=segment)
        return np.linalg.norm(np.einsum("kdn,kn->kd", self.robot.jacobian(q), dq), axis=1)

    # -- discretization ---------------------------------------------------------------------
    def fixed_speeds(self, grid: Grid):
        """Grid indices with prescribed ``a``, its values (1/s^2), a reason if impossible, and
        the name of each prescribed point."""
        kidx = grid.knot_index
        speeds = [self.boundary_speed[0]]
        index = [kidx[0]]
        names = ["boundary_speed[0]"]
        if self.knot_speed is not None:
            speeds += list(self.knot_speed)
            index += list(kidx[1:-1])
            names += [f"knot_speed[{i}] (at order[{i + 1}])"
                      for i in range(self.knot_speed.size)]
        speeds.append(self.boundary_speed[1])
        index.append(kidx[-1])
        names.append("boundary_speed[1]")
        index = np.asarray(index, dtype=int)
        speeds = np.asarray(speeds, dtype=float)
        factor = self.tool_speed_factor(grid.s[index])
        value = np.zeros_like(speeds)
        moving = speeds > 0
        problem = None
        stuck = moving & (factor < _TINY_TOOL_FACTOR)
        if stuck.any():
            j = int(np.flatnonzero(stuck)[0])
            problem = (f"{names[j]} = {speeds[j]} m/s cannot be reached: the tool does not move "
                       f"along the path there (|J q'| = {factor[j]:.3g})")
        ok = moving & ~stuck
        value[ok] = (speeds[ok] / factor[ok]) ** 2
        return index, value, problem, tuple(names)

    def layout(self, grid: Grid, scheme: str):
        """Evaluation points of a point scheme: (interval, alpha, s_eval, segment_eval).

        For ``"hull"`` these are the ends (as ``"endpoints"``); the midpoints are added in
        :meth:`discretize`.
        """
        as_choice("scheme", scheme, SCHEMES)
        N = grid.n_intervals
        k = np.arange(N)
        s, seg = grid.s, grid.segment
        if scheme == "collocation":
            return k, np.ones(N), s[:-1].copy(), seg.copy()
        if scheme == "midpoint":
            return k, np.full(N, 0.5), 0.5 * (s[:-1] + s[1:]), seg.copy()
        interval = np.repeat(k, 2)
        alpha = np.tile([1.0, 0.0], N)
        s_eval = np.column_stack([s[:-1], s[1:]]).ravel()
        if scheme in ("endpoints", "hull"):
            seg_eval = np.repeat(seg, 2)
        else:  # interpolation: single-valued data per grid point, right-hand segment at knots
            right = np.append(seg[1:], seg[-1])
            seg_eval = np.column_stack([seg, right]).ravel()
        return interval, alpha, s_eval, seg_eval

    def discretize(self, n_grid: int = 200, scheme: str = "hull") -> Discretization:
        """Grid of ``n_grid`` intervals (containing every knot) and the scheme's rows."""
        return self.discretize_on(make_grid(self.path.knots, n_grid), scheme)

    def discretize_on(self, grid: Grid, scheme: str = "hull") -> Discretization:
        """The scheme's rows on a given grid (it must contain every knot of the path)."""
        if not np.array_equal(grid.s[grid.knot_index], self.path.knots):
            raise ProblemError("grid: its knot_index does not point at the path's knots")
        interval, alpha, s_eval, seg_eval = self.layout(grid, scheme)
        inv2ds = 0.5 / grid.ds
        E = interval.size
        if scheme == "hull":  # one evaluation of the path data at the ends and the midpoints
            s_eval = np.concatenate([s_eval, 0.5 * (grid.s[:-1] + grid.s[1:])])
            seg_eval = np.concatenate([seg_eval, grid.segment])
        rows = self.rows_at(s_eval, seg_eval)
        # first-order limits (speeds: a alone) merge into one bound per point
        first = rows.squared & np.all(rows.B == 0, axis=0)
        bound_parts = []
        if first.any():
            fo = rows.columns(first)
            if scheme == "hull":
                ends, mids = fo.take(slice(0, E)), fo.take(slice(E, None))
                bound_parts = _merged_bounds(grid, interval, alpha, _speed_bounds(ends))
                # Bernstein middle rows, one per speed limit (they differ per limit, so they
                # do not merge); speed rows have no offset, so the bound is v_max^2 itself
                Ph, Qh = _bernstein_middle(
                    *_pairs(ends, alpha, inv2ds[interval]),
                    *_pairs(mids, np.full(grid.n_intervals, 0.5), inv2ds))
                for j in range(fo.n_rows):
                    bound_parts.append((np.arange(grid.n_intervals), Ph[:, j], Qh[:, j],
                                        np.full(grid.n_intervals, fo.hi[0, j])))
            else:
                bound_parts = _merged_bounds(grid, interval, alpha, _speed_bounds(fo))
            rows = rows.columns(~first)
        if bound_parts:
            bounds = [np.concatenate(x) for x in zip(*bound_parts, strict=True)]
            bounds[3] = np.minimum(bounds[3], _NO_BOUND)
        else:
            bounds = [np.zeros(0, int), np.zeros(0), np.zeros(0), np.zeros(0)]
        if scheme == "hull":
            rows, mid = rows.take(slice(0, E)), rows.take(slice(E, None))
        P, Q = _pairs(rows, alpha, inv2ds[interval])
        lo, hi = rows.lo, rows.hi
        if scheme == "hull":
            # Bernstein middle coefficient of v = row + offset
            Ph, Qh = _bernstein_middle(P, Q, *_pairs(mid, np.full(grid.n_intervals, 0.5),
                                                     inv2ds))
            off = 2 * mid.offset - 0.5 * (rows.offset[0::2] + rows.offset[1::2])
            phys_lo = rows.lo[:1] + rows.offset[:1]  # limits themselves: constant along s
            phys_hi = rows.hi[:1] + rows.offset[:1]
            P = np.concatenate([P, Ph])
            Q = np.concatenate([Q, Qh])
            lo = np.concatenate([lo, phys_lo - off])
            hi = np.concatenate([hi, phys_hi - off])
            interval = np.concatenate([interval, np.arange(grid.n_intervals)])
        fidx, fval, problem, fnames = self.fixed_speeds(grid)
        return Discretization(
            timing=self, grid=grid, scheme=scheme, interval=interval, P=P, Q=Q, lo=lo, hi=hi,
            names=rows.names, families=rows.families, fixed_index=fidx, fixed_value=fval,
            infeasible=problem, bound_interval=bounds[0], bound_P=bounds[1],
            bound_Q=bounds[2], bound_hi=bounds[3], fixed_names=fnames)

    def solve(self, method: str = "convex", n_grid: int = 200, scheme: str | None = None,
              **options):
        """Solve with an inner method; see :func:`toptour.topp.solve`."""
        from .topp import solve

        return solve(self, method=method, n_grid=n_grid, scheme=scheme, **options)

    def tool_path_length(self, n: int = 4000) -> float:
        """Length of the tool's path (m), trapezoid rule over ``n`` points."""
        s = np.linspace(0.0, 1.0, n)
        return float(np.trapezoid(self.tool_speed_factor(s), s))

