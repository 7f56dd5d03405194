"""Many timing programs on one grid: discretized, solved and certified together.

A search times many paths on one grid: a generation's orders (:func:`toptour.tour.evaluator.
solve_tours`), or the exact search's tables, every 4-tuple of nodes as a one-piece segment
program (:mod:`toptour.tour.exact.segments`): 71,280 programs of 20 intervals each for the
paper example with both elbow branches. Through the general path (one
:class:`~toptour.topp.timing.TimingProblem`, :class:`~toptour.topp.discretization.Discretization`,
solve and :func:`~toptour.topp.certify.check` each) a program costs about 1.1 ms, nearly all
of it numpy's per-call overhead on arrays of a few hundred entries: the interior-point
iterations themselves take a few tens of microseconds.

Here the path data, the hull scheme's rows (:func:`~toptour.topp.discretization.scheme_arrays`),
the scaling (:func:`~toptour.topp.scaling.scaled_arrays`) and the certificate's checks
(:func:`~toptour.topp.certify.hull_checks`) are computed for the whole batch at once, on arrays
(B, ...), by the same functions the general path calls on (...) arrays (compiled loops with a
batch axis where numba is); one compiled call runs the interior-point method of every
program. The arithmetic is the
same element by element, so a settled program's T equals the general path's.

Only what the general path settles in its first pass is returned: a program whose IPM status
is not "optimal", whose certificate asks for a rescale or for dense rows
(:func:`toptour.topp.registry.solve_discretization`), or whose prescribed speed cannot be
reached, is marked not ``settled``, and the caller solves it through the general path, which
gives it its status and message (infeasibility proofs, fallbacks, refinements).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from types import SimpleNamespace

import numpy as np

from ..constraints.base import PATH_ONLY, PathData
from ..model.path import cubic_derivatives
from .certify import DENSE_U, GRID_TOL, N_DENSE, hull_checks
from .discretization import (
    distinct_points,
    interval_points,
    layout,
    scheme_arrays,
)
from .registry import REFINE_TOL
from .scaling import scaled_arrays
from .solvers import _ipm_kernels as _k
from .solvers import ipm as _ipm
from .timing import _TINY_TOOL_FACTOR

#: the scheme the batch discretizes (the default; other schemes take the general path)
BATCH_SCHEME = "hull"


@dataclass(frozen=True, eq=False)
class CubicBatch:
    """``B`` piecewise cubic paths on the same knots, as one path of ``B * S`` pieces.

    It reads like a path to :class:`~toptour.constraints.base.PathData`:
    ``evaluate(s, segment)`` with ``segment`` the flat piece index ``b * S + j`` of each point
    (:meth:`piece`), evaluated as :meth:`PiecewiseCubicPath.evaluate` does (``t = s -
    knots[j]``, the same arithmetic).

    Parameters
    ----------
    coeffs : array (B, S, 4, n)
        Coefficients of each path's pieces in ``t = s - knots[j]`` (rad).
    knots : array (S + 1,)
    """

    coeffs: np.ndarray
    knots: np.ndarray

    @property
    def n_pieces(self) -> int:
        return self.coeffs.shape[1]

    def piece(self, b, segment) -> np.ndarray:
        """Flat piece index of segment ``segment`` of path ``b``."""
        return np.asarray(b) * self.n_pieces + np.asarray(segment)

    @cached_property
    def _columns(self) -> tuple[np.ndarray, ...]:
        c = self.coeffs.reshape((-1,) + self.coeffs.shape[2:])
        return tuple(np.ascontiguousarray(c[:, j]) for j in range(4))

    @cached_property
    def _left(self) -> np.ndarray:
        return np.tile(np.asarray(self.knots, dtype=float)[:-1], self.coeffs.shape[0])

    def path(self, b: int):
        """Path ``b`` as the path-only limits read it (``knots``, ``coeffs``, ``points``)."""
        c = self.coeffs[b]
        h = self.knots[-1] - self.knots[-2]
        end = c[-1, 0] + h * (c[-1, 1] + h * (c[-1, 2] + h * c[-1, 3]))
        return SimpleNamespace(knots=self.knots, coeffs=c,
                               points=np.concatenate([c[:, 0], end[None]]))

    def evaluate(self, s, segment, side: str = "right"):
        """``q, q', q''`` (each (K, n)) at ``s`` (K,) on flat pieces ``segment`` (K,)."""
        seg = np.asarray(segment)
        t = (np.asarray(s, dtype=float) - self._left[seg])[:, None]
        return cubic_derivatives(*(c[seg] for c in self._columns), t)


def unsupported(limits, scheme: str, entry) -> str | None:
    """Why a batch of these programs must take the general path, or None."""
    if scheme != BATCH_SCHEME:
        return f"scheme {scheme!r} (the batch discretizes {BATCH_SCHEME!r})"
    if entry.name != "ipm" or not _ipm.FAST:
        return f"inner solver {entry.name!r} (the batch runs the compiled ipm)"
    if limits.of_order(3):
        return "third-order limits"
    if not limits.timing_constraints:
        return "no limits"
    return None


@dataclass(frozen=True, eq=False)
class BatchResult:
    """What :func:`solve_batch` settled.

    Attributes
    ----------
    duration : array (B,)
        T (s) of each settled program, inf otherwise.
    settled : bool array (B,)
        Optimal and certified in the general path's first pass (else: solve it there).
    iterations : int array (B,)
        Interior-point iterations (0 where not solved).
    worst : array (B,)
        Largest limit use on the certificate's points (grid and dense), nan where not solved.
    infeasible : dict
        Program index -> message, for the settled programs that are infeasible: a prescribed
        speed that no motion on the neighbouring interval can meet (the test and the message
        of :func:`toptour.topp.diagnose.explain_fixed`).
    """

    duration: np.ndarray
    settled: np.ndarray
    iterations: np.ndarray
    worst: np.ndarray
    infeasible: dict


def _fixed(robot, batch, grid, prescribed):
    """Prescribed ``a`` (1/s^2) as :meth:`TimingProblem.fixed_speeds` gives them: grid
    indices (F,), values (B, F), and which programs can reach their prescribed speeds (B,)."""
    index, speeds, _ = prescribed
    B = batch.coeffs.shape[0]
    index = np.asarray(index, dtype=np.int64)
    speeds = np.asarray(speeds, dtype=float)
    value = np.zeros((B, index.size))
    ok = np.ones(B, bool)
    moving = np.flatnonzero(speeds > 0)
    if moving.size:
        s = grid.s[index[moving]]
        seg = np.clip(np.searchsorted(batch.knots, s, side="right") - 1, 0, batch.n_pieces - 1)
        bb = np.repeat(np.arange(B), moving.size)
        q, dq, _ = batch.evaluate(np.tile(s, B), batch.piece(bb, np.tile(seg, B)))
        factor = np.linalg.norm(robot.tool_velocity(q, dq),
                                axis=1).reshape(B, moving.size)
        stuck = factor < _TINY_TOOL_FACTOR
        ok &= ~stuck.any(axis=1)
        value[:, moving] = np.where(stuck, 0.0, (speeds[moving] / np.where(stuck, 1.0,
                                                                           factor)) ** 2)
    return index, value, ok


def batch_scheme(robot, limits, paths: CubicBatch, grid, scheme: str = BATCH_SCHEME,
                 dense_u=None):
    """The scheme's rows of every path (:func:`~toptour.topp.discretization.scheme_arrays`,
    arrays (B, ...)), from one evaluation of the path data (once per distinct point).

    Returns ``(arrays, rows, dense)``: the :class:`SchemeArrays`, the canonical rows at
    :func:`~toptour.topp.discretization.scheme_points` (B, E, R) and, with ``dense_u``, at
    those fractions of every interval (:func:`~toptour.topp.certify.dense_samples`; (B, D, R),
    else None).
    """
    B = paths.coeffs.shape[0]
    s_u, seg_u, index = distinct_points(grid, scheme)
    sig, seg = s_u, seg_u
    if dense_u is not None:
        _, _, s_d, seg_d = interval_points(grid, tuple(dense_u))
        sig, seg = np.concatenate([s_u, s_d]), np.concatenate([seg_u, seg_d])
    K1, K = s_u.size, sig.size
    rows = limits.rows(PathData(paths, robot, np.tile(sig, B),
                                paths.piece(np.repeat(np.arange(B), K), np.tile(seg, B))))
    rows = rows.batched(B)
    rows_s = rows.take(slice(0, K1)).take(index)
    interval, alpha, _, _ = layout(grid, scheme)
    return (scheme_arrays(rows_s, grid, scheme, interval, alpha), rows_s,
            rows.take(slice(K1, None)) if dense_u is not None else None)


def solve_batch(robot, limits, paths: CubicBatch, grid, prescribed,
                options=None) -> BatchResult:
    """Time ``B`` paths on one grid (hull scheme, ipm), as the general path would.

    Parameters
    ----------
    robot : Robot
    limits : Limits
        Without third-order limits (:func:`unsupported`); a path that breaks a path-only limit
        (joint positions) is left unsettled.
    paths : CubicBatch
        The paths (rad), on the grid's knots.
    grid : Grid
        The grid of every path (:func:`~toptour.topp.grid.make_grid` on ``paths.knots``).
    prescribed : (index, speeds, names)
        Grid indices (F,) with a prescribed tool speed, the speeds (m/s) and what prescribes
        each (``"boundary_speed[0]"``, ...), as :meth:`TimingProblem.prescribed_speeds` gives.
    options : IpmOptions, optional

    Returns
    -------
    BatchResult
    """
    options = _ipm.IpmOptions() if options is None else options
    B = paths.coeffs.shape[0]
    N = grid.n_intervals
    sa, rows_s, rows_d = batch_scheme(robot, limits, paths, grid, BATCH_SCHEME, DENSE_U)
    sr = scaled_arrays(sa.interval, sa.P, sa.Q, sa.lo, sa.hi, sa.bound_interval, sa.bound_P,
                       sa.bound_Q, sa.bound_hi, sa.scale)
    fidx, fval, reachable = _fixed(robot, paths, grid, prescribed)
    fval = fval / sr.sigma[:, None]
    if limits.of_order(PATH_ONLY):  # a path that leaves them: the general path says where
        reachable &= ~np.array([bool(limits.path_violation(paths.path(b))) for b in range(B)])

    a = np.zeros((B, N + 1))
    solved = np.zeros(B, bool)
    iterations = np.zeros(B, np.int64)
    proved = np.zeros(B, np.int64)
    _k.solve_many(_ipm._c_array(grid.ds, float), np.ascontiguousarray(sr.k, np.int64),
                  np.ascontiguousarray(sr.p), np.ascontiguousarray(sr.q),
                  np.ascontiguousarray(sr.rhs), fidx, np.ascontiguousarray(fval), reachable,
                  float(options.tol), int(options.max_iter), _ipm._MARGIN, True, a, solved,
                  iterations, proved)
    a *= sr.sigma[:, None]
    # make_result: the profile, its time
    a = np.maximum(a, 0.0)
    bb = np.diff(a, axis=1) / (2 * grid.ds)
    root = np.sqrt(a)
    den = root[:, :-1] + root[:, 1:]
    with np.errstate(divide="ignore"):
        dt = np.where(den > 0, 2 * np.diff(grid.s) / np.where(den > 0, den, 1.0), np.inf)
    duration = np.cumsum(dt, axis=1)[:, -1]
    solved &= np.isfinite(duration)

    # the certificate (certify.check): the scheme's points, then the dense ones
    worst_grid, _, _, worst_dense, _, _, coarse = hull_checks(rows_s, rows_d, grid, a, bb)
    coarse &= solved[:, None]
    if coarse.any():  # resample the coarse intervals at N_DENSE points
        pb, pk = np.nonzero(coarse)
        u = np.linspace(0.0, 1.0, N_DENSE)
        s_f = np.minimum(grid.s[pk, None] + grid.ds[pk, None] * u, grid.s[pk + 1, None])
        a0, a1 = a[pb, pk][:, None], a[pb, pk + 1][:, None]
        a_f = np.maximum(a0 + (a1 - a0) * u, 0.0).ravel()
        b_f = np.repeat(bb[pb, pk], N_DENSE)
        rows_f = limits.rows(PathData(paths, robot, s_f.ravel(),
                                      np.repeat(paths.piece(pb, grid.segment[pk]), N_DENSE)))
        w_f = rows_f.ratios(a_f, b_f).max(axis=1) if rows_f.n_rows else np.zeros(a_f.size)
        np.maximum.at(worst_dense, np.repeat(pb, N_DENSE), w_f)
    worst = np.where(solved, np.maximum(worst_grid, worst_dense), np.nan)
    settled = solved & (worst_grid <= 1 + GRID_TOL) & (worst_dense <= 1 + REFINE_TOL)
    infeasible = {}
    lead = (proved != _k.CORE_IPM) & reachable
    if lead.any():
        which = unmet_speed(sr, fidx, fval, N, lead)
        _, speeds, names = prescribed
        for b in np.flatnonzero(which >= 0):
            j = int(which[b])
            name, v = names[j], float(speeds[j])
            infeasible[int(b)] = (f"infeasible: {name} = {v:.6g} m/s cannot be met: no "
                                  f"motion on the neighbouring grid interval respects the "
                                  f"limits at that speed")
            settled[b] = True
    return BatchResult(duration=np.where(settled & solved, duration, np.inf), settled=settled,
                       iterations=iterations, worst=worst, infeasible=infeasible)


#: the relative and absolute margins (a in units of sigma) by which :func:`unmet_speed`
#: requires a test to fail or to pass, so that its answer is the one
#: :func:`~toptour.topp.diagnose.explain_fixed` gives in the original units
_CLEAR = (1e-7, 1e-9)


def unmet_speed(sr, fidx, fval, N: int, candidates) -> np.ndarray:
    """:func:`~toptour.topp.diagnose.explain_fixed`'s test, for a batch: per program, the
    index into ``fidx`` of the first non-zero prescribed speed (in that function's order)
    that the rows of a neighbouring interval rule out, or -1.

    The test is exact and local: with ``a`` prescribed at one end of the interval (and at the
    other, if prescribed there too), no value ``a >= 0`` at its other end meets every row.
    It runs on the scaled rows ``sr`` (a positive rescaling of each row and of ``a``: the
    same feasible set); a program where a test is within :data:`_CLEAR` of its threshold
    before the first clear failure gets -1 (the caller solves it the general way).
    """
    B = sr.p.shape[0]
    rel, ab = _CLEAR
    fixed = np.full((B, N + 1), np.nan)
    fixed[:, fidx] = fval
    found = np.full(B, -1)
    open_ = np.asarray(candidates, bool).copy()
    for j, g in enumerate(fidx.tolist()):
        for kk in (g - 1, g):
            if not 0 <= kk < N:
                continue
            m = sr.k == kk
            P, Q, H = sr.p[:, m], sr.q[:, m], sr.rhs[:, m]
            cf, cfree, other = (P, Q, kk + 1) if g == kk else (Q, P, kk)
            rhs = H - cf * fixed[:, g][:, None]
            scale = np.maximum(np.abs(H), 1e-12)
            of = fixed[:, other]
            lo_x = np.where(np.isnan(of), 0.0, of)
            hi_x = np.where(np.isnan(of), np.inf, of)
            pos, neg = cfree > 0, cfree < 0
            zero = ~(pos | neg)
            with np.errstate(divide="ignore", invalid="ignore"):
                hi_x = np.minimum(hi_x, np.where(pos, rhs / cfree, np.inf).min(axis=1,
                                                                              initial=np.inf))
                lo_x = np.maximum(lo_x, np.where(neg, rhs / cfree, -np.inf).max(
                    axis=1, initial=-np.inf))
                gap = lo_x - hi_x * (1 + rel) - ab
                near = lo_x - hi_x * (1 - rel) + ab
            z = np.where(zero, rhs / scale, np.inf).min(axis=1, initial=np.inf)
            clear = (z < -rel) | (gap > 0)
            unclear = ~clear & ((z < rel) | (near > 0))
            moving = fval[:, j] > 0
            hit = open_ & clear & moving
            found[hit] = j
            open_ &= ~(hit | unclear | (clear & ~moving))
    return found


__all__ = ["BATCH_SCHEME", "BatchResult", "CubicBatch", "batch_scheme", "solve_batch",
           "unsupported"]
