"""The arrays every inner solver reads for one path, grid and scheme.

Each constraint row is written as a linear function of the grid values ``a_k = sdot(s_k)^2``
(``b_k = (a_{k+1} - a_k) / (2 ds_k)`` is constant on each interval, so ``a`` is linear in s on
each interval). A row evaluated at a point of interval k where ``a = alpha a_k + (1 - alpha)
a_{k+1}`` and ``b = b_k`` reads ``P a_k + Q a_{k+1}`` with ``P = alpha A - B / (2 ds_k)`` and
``Q = (1 - alpha) A + B / (2 ds_k)`` in terms of the canonical ``A a + B b``.

Schemes (where the constraints hold):

``"hull"`` (default)
    ``"endpoints"`` plus one row per interval and limit that bounds the limit's use *between*
    the ends: on an interval, each row's value v(u) (u in [0, 1]) is smooth; its quadratic
    interpolant through u = 0, 1/2, 1 has Bernstein coefficients
    ``v(0), 2 v(1/2) - (v(0) + v(1)) / 2, v(1)``, and a quadratic lies within the convex hull of
    its Bernstein coefficients, so bounding all three bounds the interpolant on the whole
    interval (the remainder is O(ds^3)). Every term is linear in (a_k, a_{k+1}), so this stays a
    convex program. What the remainder leaves is caught by the certificate
    (:mod:`toptour.topp.certify`), which adds the violated rows at the dense points and
    solves again.
``"endpoints"``
    Each interval's constraints at both of its ends, with b of that interval and the path
    evaluated on that interval's own segment (one-sided q'' at knots).
``"interpolation"``
    toppra's Interpolation scheme: both ends of each interval, with single-valued path data per
    grid point (the right-hand segment at a knot, as a path wrapped for toppra gives).
``"collocation"``
    toppra's Collocation: the left end of each interval, ``(a_k, b_k)`` at ``s_k``.
``"midpoint"``
    The interval midpoint, with ``a = (a_k + a_{k+1}) / 2`` and ``b_k``.

First-order limits (joint and tool speed, declared ``order == 1`` by their constraint class)
bound ``a`` alone, so at each point they merge into one bound, the maximum-velocity curve.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from .._validate import as_choice
from ..constraints.base import FIRST_ORDER, PathData, RowSet
from ..errors import ProblemError
from . import _hull
from .grid import Grid
from .scaling import typical_a

SCHEMES = ("hull", "endpoints", "interpolation", "collocation", "midpoint")
#: schemes that promise the limits between grid points (checked on a dense resampling)
DENSE_SCHEMES = ("hull",)
#: stands for "no first-order limit here" in a merged bound row (keeps the sparsity fixed)
NO_BOUND = 1e30
#: where the certificate checks a ``"hull"`` profile between grid points: the extrema of the
#: hull's cubic remainder ``u (u - 1/2) (u - 1)`` (:mod:`toptour.topp.certify`)
DENSE_U = (0.5 - 0.5 / np.sqrt(3.0), 0.5 + 0.5 / np.sqrt(3.0))


@dataclass(frozen=True, eq=False)
class Discretization:
    """The arrays an inner solver reads for one path, grid and scheme.

    Every constraint row ``e`` belongs to one interval ``k = interval[e]`` and reads
    ``lo[e] <= P[e] a_k + Q[e] a_{k+1} <= hi[e]`` (per limit column), with
    ``a_k = sdot(s_k)^2`` in 1/s^2.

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
    fixed_names : tuple of str (F,)
        What prescribes each (``"boundary_speed[0]"``, ``"knot_speed[2] (at order[3])"``).
    infeasible : str or None
        Set when the data alone prove infeasibility (a path that leaves the joint position
        limits, a non-zero speed where the tool cannot move); solvers then return
        status "infeasible" with this message.
    bound_interval, bound_P, bound_Q, bound_hi : arrays (E1,)
        The first-order limits, merged: ``bound_P a_k + bound_Q a_{k+1} <= bound_hi``
        (k = ``bound_interval``): one per grid point (``a_k <= MVC(s_k)``, the smaller one-sided
        value at a knot) and, for "hull" and "midpoint", one per interval midpoint; for "hull"
        also one Bernstein middle row per speed limit and interval. 1e30 where no limit
        applies.
    scale : float
        A typical ``sdot^2`` (1/s^2) the limits allow, for the solvers' scaling
        (:func:`toptour.topp.scaling.typical_a`).
    extra_rows : int
        Rows added by the certificate at dense points (0 for a plain discretization).
    scheme_rows : RowSet or None
        The physical rows at the scheme's evaluation points (for ``"hull"`` the ends, then the
        midpoints), as the certificate reads them; None where not kept.
    dense_rows : RowSet or None
        For the schemes the certificate checks between grid points, the physical rows at
        :data:`DENSE_U` of every interval (:func:`interval_points`), evaluated with the scheme's
        rows in one pass over the path data; None where not kept.
    """

    timing: object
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
    fixed_names: tuple[str, ...] = ()
    infeasible: str | None = None
    bound_interval: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    bound_P: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_Q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scale: float = 1.0
    extra_rows: int = 0
    scheme_rows: RowSet | None = field(default=None, repr=False)
    dense_rows: RowSet | None = field(default=None, repr=False)

    @property
    def n_intervals(self) -> int:
        return self.grid.n_intervals

    def structure_key(self) -> tuple:
        """What the cone program's sparsity depends on (not the order's values)."""
        R = self.P.shape[1]
        return (self.grid.s.tobytes(), self.interval.tobytes(),
                np.isfinite(self.lo[0]).tobytes() if R else b"",
                np.isfinite(self.hi[0]).tobytes() if R else b"",
                self.fixed_index.tobytes(), self.bound_interval.tobytes(),
                self.bound_P.tobytes(), self.bound_Q.tobytes())

    def with_rows(self, interval, P, Q, lo, hi) -> Discretization:
        """A copy with more rows (same limit columns), e.g. the certificate's dense rows."""
        return replace(self, interval=np.concatenate([self.interval, interval]),
                       P=np.concatenate([self.P, P]), Q=np.concatenate([self.Q, Q]),
                       lo=np.concatenate([self.lo, lo]), hi=np.concatenate([self.hi, hi]),
                       extra_rows=self.extra_rows + int(np.asarray(interval).size))

    def with_bounds(self, interval, P, Q, hi) -> Discretization:
        """A copy with more first-order bound rows ``P a_k + Q a_{k+1} <= hi``."""
        return replace(self, bound_interval=np.concatenate([self.bound_interval, interval]),
                       bound_P=np.concatenate([self.bound_P, P]),
                       bound_Q=np.concatenate([self.bound_Q, Q]),
                       bound_hi=np.concatenate([self.bound_hi, hi]),
                       extra_rows=self.extra_rows + int(np.asarray(interval).size))


def _frozen(*arrays):
    for a in arrays:
        a.flags.writeable = False
    return arrays


@lru_cache(maxsize=64)
def layout(grid: Grid, scheme: str):
    """Evaluation points of a point scheme: (interval, alpha, s_eval, segment_eval), read-only
    and cached per grid (grids are cached).

    For ``"hull"`` these are the ends (as ``"endpoints"``); the midpoints are added by
    :func:`scheme_points`.
    """
    as_choice("scheme", scheme, SCHEMES)
    return _frozen(*_layout(grid, scheme))


def _layout(grid: Grid, scheme: str):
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


def pairs(rows: RowSet, alpha, inv2ds):
    """(P, Q) of canonical rows evaluated where a = alpha a_k + (1 - alpha) a_{k+1}.

    ``rows`` arrays (..., E, R) (leading batch axes allowed), ``alpha`` and ``inv2ds`` (E,)."""
    al = np.asarray(alpha, dtype=float)[:, None]
    inv = np.asarray(inv2ds, dtype=float)[:, None]
    return al * rows.A - rows.B * inv, (1 - al) * rows.A + rows.B * inv


def speed_bounds(rows: RowSet) -> np.ndarray:
    """MVC at each evaluation point: min over the (first-order) columns of ``hi / A``,
    shape (..., E)."""
    A, hi = rows.A, rows.hi
    with np.errstate(divide="ignore", invalid="ignore"):
        lim = np.where(A > 0, hi / np.where(A > 0, A, 1.0), np.inf)
    return lim.min(axis=-1) if lim.shape[-1] else np.full(rows.A.shape[:-1], np.inf)


def _merged_bounds(grid: Grid, interval, alpha, mvc):
    """Bound rows (interval, P, Q, hi) from MVC values (..., E) at points of known alpha.

    Every first-order row at a grid point (alpha 1 or 0) bounds ``a_k`` alone, and at an
    interval midpoint (alpha 1/2) bounds ``(a_k + a_{k+1}) / 2`` alone, so the rows at one
    point merge exactly into their minimum. ``P`` and ``Q`` have the shape of ``hi``.
    """
    N = grid.n_intervals
    lead = mvc.shape[:-1]
    left, right, mid = alpha == 1.0, alpha == 0.0, alpha == 0.5
    parts = []
    if left.any() or right.any():
        at_grid = np.full(lead + (N + 1,), np.inf)
        np.minimum.at(at_grid, (Ellipsis, interval[left]), mvc[..., left])
        np.minimum.at(at_grid, (Ellipsis, interval[right] + 1), mvc[..., right])
        k = np.arange(N + 1)
        last = k == N
        shape = at_grid.shape
        parts.append((np.minimum(k, N - 1), np.broadcast_to(np.where(last, 0.0, 1.0), shape),
                      np.broadcast_to(np.where(last, 1.0, 0.0), shape), at_grid))
    if mid.any():
        at_mid = np.full(lead + (N,), np.inf)
        np.minimum.at(at_mid, (Ellipsis, interval[mid]), mvc[..., mid])
        parts.append((np.arange(N), np.full(at_mid.shape, 0.5), np.full(at_mid.shape, 0.5),
                      at_mid))
    return parts


def bernstein_middle(P, Q, Pm, Qm):
    """The middle Bernstein coefficient ``2 v(1/2) - (v(0) + v(1)) / 2`` of each interval's
    row values, as (P, Q) pairs: ``P, Q`` hold the interval ends interleaved (rows 2k, 2k+1),
    ``Pm, Qm`` the midpoints (..., N, R)."""
    return (2 * Pm - 0.5 * (P[..., 0::2, :] + P[..., 1::2, :]),
            2 * Qm - 0.5 * (Q[..., 0::2, :] + Q[..., 1::2, :]))


def _hull_bound(ends, mid):
    """The tightest of a bound's values at an interval's two ends and midpoint, (..., N, R)."""
    return ends[..., 0::2, :], ends[..., 1::2, :], mid


@dataclass(frozen=True, eq=False)
class SchemeArrays:
    """The rows of a scheme, as arrays with optional leading batch axes ``...``.

    ``interval`` (E',) and ``P, Q, lo, hi`` (..., E', R) (second-order rows); ``bound_*``
    the merged first-order bounds, ``bound_interval`` (E1,), the others (..., E1); ``scale``
    (...,) a typical sdot^2 (1/s^2); ``names``, ``families`` those of the second-order
    columns (R,).
    """

    interval: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    bound_interval: np.ndarray
    bound_P: np.ndarray
    bound_Q: np.ndarray
    bound_hi: np.ndarray
    scale: np.ndarray
    names: tuple[str, ...]
    families: tuple[str, ...]


def scheme_arrays(rows: RowSet, grid: Grid, scheme: str, interval, alpha) -> SchemeArrays:
    """The scheme's rows from the canonical rows at its evaluation points.

    ``rows`` arrays (..., E, R) at :func:`layout`'s points (for ``"hull"`` followed by the N
    interval midpoints); ``interval``, ``alpha`` (E,) from :func:`layout`. Leading batch axes
    (one per program on the same grid, :mod:`toptour.topp.batch`) carry through unchanged:
    every operation is elementwise or along the points and columns axes. ``"hull"`` runs as
    compiled loops (:func:`hull_arrays`) where numba is; these numpy lines are the readable
    form (the tests hold the two equal bit for bit).
    """
    if scheme == "hull" and _hull.HAVE_NUMBA:
        return hull_arrays(rows, grid)
    N = grid.n_intervals
    inv2ds = 0.5 / grid.ds
    E = interval.size
    hull = scheme == "hull"
    scale = typical_a(rows)
    first = rows.orders == FIRST_ORDER
    bound_parts = []
    if first.any():
        fo = rows.columns(first)
        if hull:
            ends, mids = fo.take(slice(0, E)), fo.take(slice(E, None))
            bound_parts = _merged_bounds(grid, interval, alpha, speed_bounds(ends))
            # Bernstein middle rows, one per speed limit (they differ per limit, so they do
            # not merge); speed rows have no offset; the bound is the tightest over the interval
            Ph, Qh = bernstein_middle(*pairs(ends, alpha, inv2ds[interval]),
                                      *pairs(mids, np.full(N, 0.5), inv2ds))
            hi_h = np.minimum.reduce(_hull_bound(ends.hi, mids.hi))
            for j in range(fo.n_rows):
                bound_parts.append((np.arange(N), Ph[..., j], Qh[..., j], hi_h[..., j]))
        else:
            bound_parts = _merged_bounds(grid, interval, alpha, speed_bounds(fo))
        rows = rows.columns(~first)
    lead = rows.A.shape[:-2]
    if bound_parts:
        bi = np.concatenate([x[0] for x in bound_parts])
        bP, bQ, bhi = (np.concatenate([x[i] for x in bound_parts], axis=-1) for i in (1, 2, 3))
        bhi = np.minimum(bhi, NO_BOUND)
    else:
        bi, bP, bQ, bhi = np.zeros(0, int), *(np.zeros(lead + (0,)) for _ in range(3))
    if hull:
        rows, mid = rows.take(slice(0, E)), rows.take(slice(E, None))
    P, Q = pairs(rows, alpha, inv2ds[interval])
    lo, hi = rows.lo, rows.hi
    if hull:
        # Bernstein middle coefficient of v = row + offset, within the physical limits (their
        # tightest value over the interval)
        Ph, Qh = bernstein_middle(P, Q, *pairs(mid, np.full(N, 0.5), inv2ds))
        off = 2 * mid.offset - 0.5 * (rows.offset[..., 0::2, :] + rows.offset[..., 1::2, :])
        phys_lo = np.maximum.reduce(_hull_bound(rows.lo + rows.offset, mid.lo + mid.offset))
        phys_hi = np.minimum.reduce(_hull_bound(rows.hi + rows.offset, mid.hi + mid.offset))
        P = np.concatenate([P, Ph], axis=-2)
        Q = np.concatenate([Q, Qh], axis=-2)
        lo = np.concatenate([lo, phys_lo - off], axis=-2)
        hi = np.concatenate([hi, phys_hi - off], axis=-2)
        interval = np.concatenate([interval, np.arange(N)])
    return SchemeArrays(interval=interval, P=P, Q=Q, lo=lo, hi=hi, bound_interval=bi,
                        bound_P=bP, bound_Q=bQ, bound_hi=bhi, scale=scale, names=rows.names,
                        families=rows.families)


def hull_arrays(rows: RowSet, grid: Grid) -> SchemeArrays:
    """:func:`scheme_arrays` for ``"hull"``, compiled (:func:`toptour.topp._hull.hull_arrays`,
    the same arithmetic, held equal to the numpy form by the tests): rows (E, R) for one
    program, or (B, E, R) for a batch (:mod:`toptour.topp.batch`)."""
    first = rows.orders == FIRST_ORDER
    single = rows.A.ndim == 2
    c = (lambda x: np.ascontiguousarray(x)[None]) if single else np.ascontiguousarray
    out = _hull.hull_arrays(c(rows.A), c(rows.B), c(rows.lo), c(rows.hi), c(rows.offset), first,
                            grid.ds)
    interval, P, Q, lo, hi, bi, bP, bQ, bhi, scale = out
    if single:
        P, Q, lo, hi, bP, bQ, bhi, scale = P[0], Q[0], lo[0], hi[0], bP[0], bQ[0], bhi[0], \
            np.float64(scale[0])
    second = (~first).tolist()
    return SchemeArrays(interval=interval, P=P, Q=Q, lo=lo, hi=hi, bound_interval=bi,
                        bound_P=bP, bound_Q=bQ, bound_hi=bhi, scale=scale,
                        names=tuple(n for n, k in zip(rows.names, second, strict=True) if k),
                        families=tuple(f for f, k in zip(rows.families, second, strict=True)
                                       if k))


@lru_cache(maxsize=64)
def scheme_points(grid: Grid, scheme: str):
    """Where the scheme evaluates the path data: :func:`layout`'s points and, for ``"hull"``,
    the N interval midpoints after them (alpha 1/2): (interval, alpha, s, segment), each
    (E,) or (E + N,), read-only and cached per grid. The scheme's rows
    (:func:`scheme_arrays`) take :func:`layout`'s interval and alpha; the certificate checks
    all of these points."""
    interval, alpha, s_eval, seg_eval = layout(grid, scheme)
    if scheme != "hull":
        return interval, alpha, s_eval, seg_eval
    # one evaluation of the path data at the ends and the midpoints
    N = grid.n_intervals
    return _frozen(np.concatenate([interval, np.arange(N)]),
                   np.concatenate([alpha, np.full(N, 0.5)]),
                   np.concatenate([s_eval, 0.5 * (grid.s[:-1] + grid.s[1:])]),
                   np.concatenate([seg_eval, grid.segment]))


@lru_cache(maxsize=64)
def interval_points(grid: Grid, u: tuple):
    """The fractions ``u`` of every interval: (interval k, u, s, segment), each (N * len(u),),
    in order of interval, read-only and cached per grid."""
    N = grid.n_intervals
    u = np.asarray(u, dtype=float)
    k = np.repeat(np.arange(N), u.size)
    s = (grid.s[:-1, None] + grid.ds[:, None] * u[None, :]).ravel()
    return _frozen(k, np.tile(u, N), np.minimum(s, grid.s[k + 1]), grid.segment[k].copy())


@lru_cache(maxsize=64)
def distinct_points(grid: Grid, scheme: str):
    """The distinct (s, segment) pairs of :func:`scheme_points` and where each of its
    points is among them: (s (D,), segment (D,), index (E + N,) or (E,)). Interior grid points
    off the knots end one interval and start the next on the same segment, so the ``"hull"``
    and ``"endpoints"`` layouts evaluate the path data there once, not twice (600 -> 410
    points at N = 200 over 10 segments for ``"hull"``). Cached per grid (grids are cached)."""
    _, _, s_eval, seg_eval = scheme_points(grid, scheme)
    u, index = np.unique(s_eval + 1j * seg_eval, return_inverse=True)
    return _frozen(u.real.copy(), u.imag.astype(int), index.ravel())


def discretize_on(timing, grid: Grid, scheme: str = "hull") -> Discretization:
    """The scheme's rows for ``timing`` on a given grid (it must contain every knot)."""
    if not np.array_equal(grid.s[grid.knot_index], timing.path.knots):
        raise ProblemError("grid: its knot_index does not point at the path's knots")
    infeasible = timing.limits.path_violation(timing.path)
    interval, alpha, _, _ = layout(grid, scheme)
    s_u, seg_u, index = distinct_points(grid, scheme)
    dense = None
    if scheme in DENSE_SCHEMES:  # the certificate's points, in the same pass
        _, _, s_d, seg_d = interval_points(grid, DENSE_U)
        both = timing.limits.rows(PathData(timing.path, timing.robot,
                                           np.concatenate([s_u, s_d]),
                                           np.concatenate([seg_u, seg_d])))
        rows, dense = both.take(index), both.take(slice(s_u.size, None))
    else:
        rows = timing.limits.rows(PathData(timing.path, timing.robot, s_u, seg_u)).take(index)
    sa = scheme_arrays(rows, grid, scheme, interval, alpha)
    fidx, fval, problem, fnames = timing.fixed_speeds(grid)
    if infeasible is None:
        infeasible = problem
    return Discretization(
        timing=timing, grid=grid, scheme=scheme, interval=sa.interval, P=sa.P, Q=sa.Q,
        lo=sa.lo, hi=sa.hi, names=sa.names, families=sa.families,
        fixed_index=fidx, fixed_value=fval, fixed_names=fnames, infeasible=infeasible,
        bound_interval=sa.bound_interval, bound_P=sa.bound_P, bound_Q=sa.bound_Q,
        bound_hi=sa.bound_hi, scale=float(sa.scale), scheme_rows=rows, dense_rows=dense)


def bare_discretization(timing, grid: Grid, scheme: str) -> Discretization:
    """The grid, scheme and prescribed speeds without rows: for solvers that build their own
    (toppra), whose results are checked by the certificate on the path data itself."""
    as_choice("scheme", scheme, SCHEMES)
    fidx, fval, problem, fnames = timing.fixed_speeds(grid)
    z = np.zeros((0, 0))
    return Discretization(
        timing=timing, grid=grid, scheme=scheme, interval=np.zeros(0, int), P=z, Q=z, lo=z,
        hi=z, names=(), families=(), fixed_index=fidx, fixed_value=fval, fixed_names=fnames,
        infeasible=timing.limits.path_violation(timing.path) or problem)


__all__ = ["DENSE_SCHEMES", "DENSE_U", "Discretization", "NO_BOUND", "SCHEMES", "SchemeArrays",
           "bare_discretization", "bernstein_middle", "discretize_on",
           "interval_points", "layout", "pairs", "scheme_arrays", "scheme_points", "speed_bounds"]
